#pragma once
// Phase of the base motion in a movie of a vibrated cell. The base, walls and bed
// move with the box, so the row-mean intensity profile of each frame is the first
// frame's shifted vertically; the shift s(t) (integer search, refined by a parabola)
// is fitted by s(t) = a sin(wt) + b cos(wt) + c at the known drive frequency.
// Image rows grow downward, so the base height z(t) = -s(t) = R sin(wt + phase).
#include <cstdint>
#include <vector>

#include "shakelab/vision/frame.hpp"
#include "shakelab/vision/frame_source.hpp"

namespace shakelab::vision {

struct BasePhaseEstimate {
  double phase_rad = 0;        // base height z = R sin(2 pi f t + phase_rad)
  double amplitude_px = 0;     // R
  double rms_residual_px = 0;  // of the sine fit
  std::int64_t frames = 0;     // frames fitted
};

// Vertical shift (px, rows down) of each frame's row-mean profile against the first
// frame's, searched within +/- max(4, height / 6) rows.
class BaseShiftTracker {
 public:
  void add(const Frame& f);
  const std::vector<double>& time_s() const { return t_; }
  const std::vector<double>& shift_px() const { return s_; }

 private:
  std::vector<double> ref_, cur_, t_, s_;
};

// Least-squares sine fit of shifts (rows down) at shake_hz. Throws shakelab::Error
// when fewer than 8 shifts are given or the times do not sample the period.
BasePhaseEstimate fit_base_phase(const std::vector<double>& time_s, const std::vector<double>& shift_px,
                                 double shake_hz);

// Both over the first max_frames frames of `src`. Throws as fit_base_phase, the
// message naming the source's path.
BasePhaseEstimate estimate_base_phase(FrameSource& src, double shake_hz, std::int64_t max_frames);

}  // namespace shakelab::vision
