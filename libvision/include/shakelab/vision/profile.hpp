#pragma once
// Strip-averaged intensity profiles I(x, t): the mean of each pixel column inside
// a horizontal strip of rows, frame by frame, and their time statistics.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "shakelab/vision/image.hpp"

namespace shakelab::vision {

// Rows [row_begin, row_end) of the image (rows grow downward).
struct Strip {
  int row_begin = 0;
  int row_end = 0;
  int rows() const { return row_end - row_begin; }
};

// A strip given in particle diameters above the container base. The base is at
// image row base_row (heights grow upward, rows downward); the strip is centred
// center_d diameters above it and height_d diameters high. Rounded to whole rows.
struct StripInDiameters {
  double diameter_px = 0;
  double base_row = 0;
  double center_d = 1.0;
  double height_d = 2.0;
};
Strip to_pixels(const StripInDiameters& s);
// Throws shakelab::Error naming `option` if the strip is empty or leaves the image.
void check_strip(const Strip& s, int image_height, const std::string& option);

// Mean of each column over the strip, times `scale` (e.g. 1/max_level to give a
// fraction of full scale). out must hold image.width() values.
void strip_profile(ImageView<std::uint16_t> image, const Strip& strip, float scale, float* out);
void strip_profile(ImageView<std::uint8_t> image, const Strip& strip, float scale, float* out);

// Running per-column mean and standard deviation over frames (Welford, in double so
// that thousands of frames do not lose precision).
class ProfileStatistics {
 public:
  explicit ProfileStatistics(int width);
  void add(const float* profile);
  std::int64_t count() const { return n_; }
  std::vector<float> mean() const;
  // Population standard deviation over frames (0 for a single frame).
  std::vector<float> std_dev() const;

 private:
  std::int64_t n_ = 0;
  std::vector<double> mean_, m2_;
};

// Space-time diagram of profiles: `expected` frames binned into at most max_rows
// rows (frame n goes to row n * rows / expected), each row the mean of its frames.
class SpaceTimeBins {
 public:
  SpaceTimeBins(std::int64_t expected_frames, int width, int max_rows);
  void add(const float* profile);
  int rows() const { return rows_; }
  int width() const { return width_; }
  // [rows, width] row-major; NaN in rows that received no frame.
  std::vector<float> values() const;

 private:
  std::int64_t expected_, n_ = 0;
  int width_, rows_;
  std::vector<float> sum_;
  std::vector<int> count_;
};

}  // namespace shakelab::vision
