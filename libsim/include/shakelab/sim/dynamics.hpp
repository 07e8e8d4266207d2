#pragma once
// Free flight, contact-time roots and the vibrating box: every trajectory question
// the event-driven simulator asks is answered here, and nowhere else.
//
// Frame: lab frame, SI units. x along the cell length, y across its depth, z
// vertical and upward; z = 0 is the base's mean (rest) height. Gravity is -g z.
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

// The box's vertical motion: a bi-parabolic interpolation of A sin(2 pi f t)
// (Rivas et al., New J. Phys. 13, 055018, 2011). Each half period is one parabola
// through the sine's zero crossings and its extremum:
//   first half  (phase u = f (t - t0) in [0, 1/2)): z = 16 A u (1/2 - u),
//   second half (u in [1/2, 1)):                    z = -16 A (u - 1/2)(1 - u),
// so the interpolation matches the sine's amplitude, zero crossings and period
// exactly; its acceleration is a constant -/+ 32 A f^2 in each half, i.e. an
// effective Gamma_bp = 32 A f^2 / g = (8 / pi^2) Gamma = 0.811 Gamma for the
// nominal Gamma = 4 pi^2 A f^2 / g. DriveConfig::match_acceleration instead scales
// A by pi^2/8 so that the constant acceleration equals the sine's peak (Gamma_bp =
// Gamma, amplitude 1.234 A). The peak box speed is 8 A f (sine: 2 pi A f).
//
// The frequency is constant within a period; a sweep changes it at period starts
// (z = 0 there), by sweep_rate_hz_per_s times the period just finished.
struct DriveConfig {
  double amplitude_m = 0.0;  // A of the sine (the bi-parabola's amplitude unless match_acceleration)
  double shake_hz = 0.0;     // f; 0 = static box
  bool match_acceleration = false;
  double sweep_rate_hz_per_s = 0.0;  // 0 = fixed frequency
  double sweep_end_hz = 0.0;         // up-sweep stops (or turns) here
  bool sweep_return = false;         // after reaching sweep_end_hz, sweep back down to the start
};

class Drive {
 public:
  Drive() = default;
  explicit Drive(const DriveConfig& c);
  // Bi-parabola amplitude actually used (m).
  double amplitude_bp_m() const { return a_bp_; }
  double shake_hz() const { return f_; }
  std::int64_t period_index() const { return period_; }
  double period_start_s() const { return t0_; }
  // End of the current period (kInf for a static box).
  double period_end_s() const { return t_end_; }
  // Moves to the next period (call exactly at period_end_s()).
  void advance_period();
  // Segment (0 = first half, 1 = second half) containing t of the current period.
  int segment(double t) const { return t >= t_half_ ? 1 : 0; }
  double segment_end_s(int seg) const { return seg == 0 ? t_half_ : t_end_; }
  // Position, velocity, acceleration of the box at time t (t in the current period).
  double z(double t) const;
  double v(double t) const;
  double a(double t) const { return f_ == 0 ? 0.0 : (segment(t) == 0 ? -acc_ : acc_); }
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
  double a_bp_ = 0, f_ = 0, t0_ = 0, t_half_ = kInf, t_end_ = kInf, acc_ = 0;
  double rate_ = 0, end_hz_ = 0, start_hz_ = 0;
  std::int64_t period_ = 0;
  bool returning_ = false;
};

}  // namespace shakelab::sim
