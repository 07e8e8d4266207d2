#pragma once
// Free flight, contact-time roots and the vibrating box: every trajectory question
// the event-driven simulator asks is answered here, and nowhere else.
//
// Frame: lab frame, SI units. x along the cell length, y across its depth, z
// vertical and upward; z = 0 is the base's mean (rest) height. Gravity is -g z.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

namespace shakelab::sim {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;

struct Vec3 {
  double x = 0, y = 0, z = 0;
  double& operator[](int k) { return k == 0 ? x : (k == 1 ? y : z); }
  double operator[](int k) const { return k == 0 ? x : (k == 1 ? y : z); }
};
inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
inline Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline Vec3 operator*(Vec3 a, double s) { return {s * a.x, s * a.y, s * a.z}; }
inline Vec3& operator+=(Vec3& a, Vec3 b) { a.x += b.x; a.y += b.y; a.z += b.z; return a; }
inline Vec3& operator-=(Vec3& a, Vec3 b) { a.x -= b.x; a.y -= b.y; a.z -= b.z; return a; }
inline double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline double norm2(Vec3 a) { return dot(a, a); }
inline Vec3 cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

// Stable contact detection (Bannerman, Strobl, Formella & Poeschel, arXiv:1211.6718).
// The gap (positive = apart) evolves as f(t) = c + b t + a t^2 / 2 for t >= 0.
// Returns the earliest t >= 0 at which the bodies are in contact (f <= 0) and
// approaching (f' < 0), or kInf when that never happens:
//  * overlapping (c <= 0) and approaching (b < 0): now (t = 0);
//  * overlapping and receding with a >= 0: never;
//  * overlapping and receding with a < 0: at the second root if the gap opens, else
//    at the turning point where the bodies start to approach;
//  * apart: the first root with f' <= 0, in cancellation-free form.
// Overlaps left by round-off therefore never hide a collision and never cause one
// between receding bodies, which is what keeps long runs from leaking particles.
inline double contact_time(double c, double b, double a) {
  if (c <= 0) {
    if (b < 0) return 0.0;
    if (a >= 0) return kInf;
    const double disc = b * b - 2.0 * a * c;  // <= b^2 since a < 0, c <= 0
    if (disc <= 0) return -b / a;
    return (b + std::sqrt(disc)) / (-a);
  }
  if (a == 0) return b < 0 ? -c / b : kInf;
  const double disc = b * b - 2.0 * a * c;
  if (a > 0) {
    if (b >= 0 || disc < 0) return kInf;
    return 2.0 * c / (-b + std::sqrt(disc));
  }
  const double s = std::sqrt(disc);  // a < 0: disc > b^2, one positive root
  return b <= 0 ? 2.0 * c / (-b + s) : (b + s) / (-a);
}

// Time for a hard-sphere pair at relative position dr and velocity dv (gravity
// cancels between two particles, so relative motion is linear) to touch at centre
// distance sigma. kInf when they never do.
inline double pair_contact_time(Vec3 dr, Vec3 dv, double sigma) {
  return contact_time(norm2(dr) - sigma * sigma, 2.0 * dot(dr, dv), 2.0 * norm2(dv));
}

// The box's vertical motion. Two shapes (DriveConfig::shape):
//
// * kBiparabola (default): a bi-parabolic interpolation of A sin(2 pi f t) (Rivas et
//   al., New J. Phys. 13, 055018, 2011). Each half period is one parabola through
//   the sine's zero crossings and its extremum, with stroke amplitude A_bp:
//     first half  (phase u = f (t - t0) in [0, 1/2)): z = 16 A_bp u (1/2 - u),
//     second half (u in [1/2, 1)):                    z = -16 A_bp (u - 1/2)(1 - u),
//   constant acceleration -/+ 32 A_bp f^2 per half and peak box speed 8 A_bp f.
//   DriveConfig::match picks A_bp:
//     kAmplitude:    A_bp = A            (Gamma_bp = 32 A f^2/g = 0.811 Gamma, peak speed 1.27 x sine)
//     kAcceleration: A_bp = pi^2 A / 8   (Gamma_bp = Gamma, peak speed 1.57 x sine)
//     kVelocity:     A_bp = pi A / 4     (peak speed 2 pi A f = sine's, Gamma_bp = 0.637 Gamma)
//   with Gamma = 4 pi^2 A f^2 / g the nominal (sine) value.
// * kSine: z = A sin(2 pi f (t - t0)) exactly. Base and lid contacts are then roots
//   of a transcendental gap; contact_time() finds them by splitting each period where
//   the gap's curvature changes sign (sin = 1/Gamma), so that on every piece the gap's
//   derivative is monotone, and bracketing the root (safeguarded Newton, to adjacent
//   doubles).
//
// The frequency is constant within a period; a sweep changes it at period starts
// (z = 0 there), by sweep_rate_hz_per_s times the period just finished.
enum class DriveShape { kBiparabola, kSine };
enum class DriveMatch { kAmplitude, kAcceleration, kVelocity };

struct DriveConfig {
  double amplitude_m = 0.0;  // A of the sine
  double shake_hz = 0.0;     // f; 0 = static box
  DriveShape shape = DriveShape::kBiparabola;
  DriveMatch match = DriveMatch::kAmplitude;  // bi-parabola only
  double gravity_m_s2 = 9.81;  // places the sine's curvature split points (set by Simulation)
  double sweep_rate_hz_per_s = 0.0;  // 0 = fixed frequency
  double sweep_end_hz = 0.0;         // up-sweep stops (or turns) here
  bool sweep_return = false;         // after reaching sweep_end_hz, sweep back down to the start
};

// Safeguarded Newton on a bracket [lo, hi] with f(lo) > 0 >= f(hi) (df: f's
// derivative): returns a point within an ulp or two of the sign change (as exact as
// f can be evaluated). Newton steps that leave the shrinking bracket or do not halve
// it every other step become bisections, so it always terminates: at most ~64
// bisections of a double interval, typically 4-6 Newton steps.
template <class F, class DF>
double bracket_root(F f, DF df, double lo, double hi) {
  double x = 0.5 * (lo + hi), width_old = hi - lo;
  for (int it = 0; it < 200; ++it) {
    const double fx = f(x);
    if (fx > 0) lo = x;
    else hi = x;
    if (!(std::nextafter(lo, hi) < hi)) return hi;
    const double d = df(x);
    const double xn = d != 0 ? x - fx / d : x;
    if (xn > lo && xn < hi && std::abs(xn - x) <= 0.5 * width_old) {
      if (std::abs(xn - x) <= 2.5e-16 * std::abs(x)) return xn;  // Newton converged to an ulp
      width_old = std::abs(xn - x);
      x = xn;
    } else {
      width_old = hi - lo;
      x = lo + 0.5 * (hi - lo);
    }
  }
  return hi;
}

class Drive {
 public:
  Drive() = default;
  explicit Drive(const DriveConfig& c);
  // Stroke amplitude actually used (m): A_bp for the bi-parabola, A for the sine.
  double amplitude_bp_m() const { return a_bp_; }
  double shake_hz() const { return f_; }
  DriveShape shape() const { return cfg_.shape; }
  // Largest |box acceleration| of the current period (m/s^2): 32 A_bp f^2 or 4 pi^2 A f^2.
  double peak_acceleration_m_s2() const;
  // Largest box speed of the current period (m/s): 8 A_bp f or 2 pi A f.
  double peak_speed_m_s() const;
  std::int64_t period_index() const { return period_; }
  double period_start_s() const { return t0_; }
  // End of the current period (kInf for a static box).
  double period_end_s() const { return t_end_; }
  // Moves to the next period (call exactly at period_end_s()).
  void advance_period();
  // Segments of the current period: the bi-parabola's two halves; for the sine the
  // pieces between the phases where the box acceleration is -g (sin = 1/Gamma), on
  // each of which a free particle's gap to the base or lid has curvature of one sign.
  int segment(double t) const {
    int k = 0;
    while (k + 1 < nseg_ && t >= seg_end_[static_cast<std::size_t>(k)]) ++k;
    return k;
  }
  double segment_end_s(int seg) const { return seg_end_[static_cast<std::size_t>(seg)]; }
  // Position, velocity, acceleration of the box at time t (t in the current period).
  double z(double t) const;
  double v(double t) const;
  double a(double t) const;
  // Earliest time s in [t, end of t's segment] at which a free particle at height zp
  // with vertical velocity vp at time t (gravity g) touches the base (lid = false:
  // gap = zp(s) - z_box(s) - offset_m) or the lid (lid = true: gap = z_box(s) +
  // offset_m - zp(s)) while approaching, by the stable-detection rules of
  // contact_time (overlapping and approaching: now; overlapping and receding: when
  // the gap starts to close). kInf when that does not happen within the segment.
  double wall_contact_time(double t, double zp, double vp, double g, double offset_m, bool lid) const;
  // Full state for checkpoints.
  struct State {
    double f = 0, t0 = 0, rate = 0, end_hz = 0, start_hz = 0;
    std::int64_t period = 0;
    std::int64_t returning = 0;
  };
  State state() const { return {f_, t0_, rate_, end_hz_, start_hz_, period_, returning_ ? 1 : 0}; }
  void set_state(const State& s);

 private:
  void refresh();
  DriveConfig cfg_;
  double a_bp_ = 0, f_ = 0, t0_ = 0, t_half_ = kInf, t_end_ = kInf, acc_ = 0, omega_ = 0;
  double rate_ = 0, end_hz_ = 0, start_hz_ = 0;
  std::array<double, 3> seg_end_{kInf, kInf, kInf};
  int nseg_ = 1;
  std::int64_t period_ = 0;
  bool returning_ = false;
};

}  // namespace shakelab::sim
