#pragma once
// The base plate followed through a movie and the /base file format (docs/formats.md):
// the one writer of /base/..., used by `shakelab base`; BaseSeriesBuilder is also what
// `profile --follow-base` uses to place its strip in the container's frame.
#include <cstdint>
#include <string>
#include <vector>

#include "shakelab/vision/base.hpp"
#include "shakelab/vision/frame.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/symmetry.hpp"

namespace shakelab::vision {

// Per-frame base detections of a movie, in frame order. Rows are rows of the
// delivered (ROI) frame, growing downward; NaN where the base was not found.
struct BaseSeries {
  std::vector<double> row_px, time_s;
  std::vector<std::int64_t> frame_index, columns_used;
  std::vector<double> true_row_px;  // simulation input: the recorded box position's row (else empty)
  Walls walls;                      // from the first frame (walls are static)
  std::int64_t found = 0;           // frames with a base
  std::int64_t first_failure = -1;  // first frame without one (-1: none)
  std::string first_failure_reason;

  std::int64_t frames() const { return static_cast<std::int64_t>(frame_index.size()); }
  // Largest |row - true row| over frames with both (0 without a truth).
  double max_true_error_px() const;
};

// Detects the base in each frame added (walls on the first, then detect_base seeded
// with the last row found) and records it in a BaseSeries.
class BaseSeriesBuilder {
 public:
  explicit BaseSeriesBuilder(BaseOptions options) : options_(options) {}
  // `true_row_px`: the recorded row of a simulation input (NaN for a movie).
  void add(const Frame& frame, double true_row_px);
  const BaseSeries& series() const { return s_; }
  // Throws shakelab::Error naming `input_name` when no frame was added or fewer
  // than half show a base (a few failures, e.g. a particle cloud hiding the plate,
  // stay NaN and are left out of the fit).
  const BaseSeries& finish(const std::string& input_name);

 private:
  BaseOptions options_;
  BaseSeries s_;
  Image<float> scaled_;
};

// The drive measured from the base motion: the sine fit and, with a scale, the
// amplitude in metres and Gamma = 4 pi^2 A f^2 / g.
struct BaseDrive {
  SineFit fit;  // fit.ok false: see no_fit_reason
  std::string no_fit_reason;
  double px_per_m = 0;  // > 0: amplitude_m and gamma are set
  double amplitude_m = 0, gamma = 0;
};
BaseDrive measure_drive(const BaseSeries& s, double fps, double px_per_m);

// The drive frequency from the base motion, as an analysis's drive estimate
// (symmetry --follow-base without --shake-hz): found only when the sine fit
// succeeds, the plate moves at least kMinDriveAmplitudePx and the fit's RMS residual
// is at most kMaxDriveResidualFraction of the amplitude (a plate that hardly moves,
// or moves unlike a sine, does not measure the drive; the caller falls back to
// the bed's signals).
inline constexpr double kMinDriveAmplitudePx = 1.0;
inline constexpr double kMaxDriveResidualFraction = 0.25;
DriveEstimate drive_from_base(const BaseSeries& s, double fps);

// Writes /base/row_px, time_s, frame_index, columns_used (true_row_px for a
// simulation input) and the /base attributes (fit, walls, source).
void write_base(H5Writer& h5, const BaseSeries& s, const BaseDrive& d, const std::string& source_file, double fps);

// "base: 250 of 250 frames: A = ... px, f = ... Hz, ..., Gamma = ..."
std::string summarize(const BaseSeries& s, const BaseDrive& d);

}  // namespace shakelab::vision
