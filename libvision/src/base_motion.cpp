#include "shakelab/vision/base_motion.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "shakelab/vision/error.hpp"

namespace shakelab::vision {
namespace {
constexpr double kTwoPi = 2 * std::numbers::pi;

double det3(const double q[3][3]) {
  return q[0][0] * (q[1][1] * q[2][2] - q[1][2] * q[2][1]) - q[0][1] * (q[1][0] * q[2][2] - q[1][2] * q[2][0]) +
         q[0][2] * (q[1][0] * q[2][1] - q[1][1] * q[2][0]);
}
}  // namespace

void BaseShiftTracker::add(const Frame& f) {
  const int h = f.height(), w = f.width();
  const int max_shift = std::max(4, h / 6);
  cur_.resize(static_cast<std::size_t>(h));
  for (int y = 0; y < h; ++y) {
    const auto* r = f.pixels.row(y);
    double sum = 0;
    for (int x = 0; x < w; ++x) sum += r[x];
    cur_[static_cast<std::size_t>(y)] = sum / w;
  }
  if (ref_.empty()) ref_ = cur_;
  // Integer shift minimising the mean squared difference, refined by a parabola.
  std::vector<double> cost(static_cast<std::size_t>(2 * max_shift + 1));
  for (int k = -max_shift; k <= max_shift; ++k) {
    double c = 0;
    int n = 0;
    for (int y = std::max(0, -k); y < std::min(h, h - k); ++y) {
      const double d = cur_[static_cast<std::size_t>(y + k)] - ref_[static_cast<std::size_t>(y)];
      c += d * d;
      ++n;
    }
    cost[static_cast<std::size_t>(k + max_shift)] = n ? c / n : 1e300;
  }
  const auto best = std::min_element(cost.begin(), cost.end()) - cost.begin();
  double shift = static_cast<double>(best - max_shift);
  if (best > 0 && best + 1 < static_cast<std::ptrdiff_t>(cost.size())) {
    const double cm = cost[static_cast<std::size_t>(best - 1)], c0 = cost[static_cast<std::size_t>(best)],
                 cp = cost[static_cast<std::size_t>(best + 1)];
    const double den = cm - 2 * c0 + cp;
    if (den > 0) shift += 0.5 * (cm - cp) / den;
  }
  t_.push_back(f.time_s);
  s_.push_back(shift);
}

BasePhaseEstimate fit_base_phase(const std::vector<double>& t, const std::vector<double>& s, double shake_hz) {
  SHAKELAB_ASSERT(t.size() == s.size());
  BasePhaseEstimate e;
  e.frames = static_cast<std::int64_t>(t.size());
  if (e.frames < 8)
    throw Error("base phase: " + std::to_string(e.frames) + " frames; need at least 8 (two per period or more)");
  // Least squares for (a, b, c): normal equations, 3 x 3, by Cramer's rule.
  double m[3][3] = {}, v[3] = {};
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double phi[3] = {std::sin(kTwoPi * shake_hz * t[i]), std::cos(kTwoPi * shake_hz * t[i]), 1.0};
    for (int a = 0; a < 3; ++a) {
      v[a] += phi[a] * s[i];
      for (int b = 0; b < 3; ++b) m[a][b] += phi[a] * phi[b];
    }
  }
  const double d = det3(m);
  if (!(std::fabs(d) > 1e-12))
    throw Error("base phase: frame times do not sample the drive period (check the frame rate and drive frequency)");
  double coef[3];
  for (int c = 0; c < 3; ++c) {
    double q[3][3];
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) q[a][b] = b == c ? v[a] : m[a][b];
    coef[c] = det3(q) / d;
  }
  e.amplitude_px = std::hypot(coef[0], coef[1]);
  e.phase_rad = std::atan2(-coef[1], -coef[0]);
  double ss = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double fit =
        coef[0] * std::sin(kTwoPi * shake_hz * t[i]) + coef[1] * std::cos(kTwoPi * shake_hz * t[i]) + coef[2];
    ss += (s[i] - fit) * (s[i] - fit);
  }
  e.rms_residual_px = std::sqrt(ss / static_cast<double>(t.size()));
  return e;
}

BasePhaseEstimate estimate_base_phase(FrameSource& src, double shake_hz, std::int64_t max_frames) {
  BaseShiftTracker tracker;
  Frame f;
  while (static_cast<std::int64_t>(tracker.time_s().size()) < max_frames && src.next(f)) tracker.add(f);
  const auto n = static_cast<std::int64_t>(tracker.time_s().size());
  if (n < 8)
    throw Error("'" + src.info().path + "' gives only " + std::to_string(n) +
                " frames; need at least 8 (two per period or more)");
  return fit_base_phase(tracker.time_s(), tracker.shift_px(), shake_hz);
}

}  // namespace shakelab::vision
