#include "shakelab/vision/profile.hpp"

#include <algorithm>
#include <cmath>

#include "shakelab/vision/error.hpp"

namespace shakelab::vision {

Strip to_pixels(const StripInDiameters& s) {
  if (!(s.diameter_px > 0))
    throw Error("StripInDiameters::diameter_px = " + std::to_string(s.diameter_px) + ": expected > 0");
  if (!(s.height_d > 0))
    throw Error("StripInDiameters::height_d = " + std::to_string(s.height_d) + ": expected > 0");
  // Heights above the base grow upward, image rows downward.
  const double center_row = s.base_row - s.center_d * s.diameter_px;
  const double half = 0.5 * s.height_d * s.diameter_px;
  Strip out;
  out.row_begin = static_cast<int>(std::lround(center_row - half));
  out.row_end = static_cast<int>(std::lround(center_row + half));
  if (out.row_end <= out.row_begin) out.row_end = out.row_begin + 1;
  return out;
}

void check_strip(const Strip& s, int image_height, const std::string& option) {
  if (s.row_begin < 0 || s.row_end > image_height || s.row_end <= s.row_begin)
    throw Error(option + ": strip rows " + std::to_string(s.row_begin) + ":" +
                std::to_string(s.row_end) + " are outside the image (rows 0:" +
                std::to_string(image_height) + ")");
}

namespace {
template <class T>
void strip_profile_impl(ImageView<T> image, const Strip& strip, float scale, float* out) {
  SHAKELAB_ASSERT(strip.row_begin >= 0 && strip.row_end <= image.height());
  const int w = image.width();
  // Integer column sums first (exact for any strip height below 2^16 rows at 16 bit).
  thread_local std::vector<std::uint32_t> sums;
  sums.assign(static_cast<std::size_t>(w), 0);
  for (int y = strip.row_begin; y < strip.row_end; ++y) {
    const T* r = image.row(y);
    for (int x = 0; x < w; ++x) sums[static_cast<std::size_t>(x)] += r[x];
  }
  const float k = scale / static_cast<float>(strip.rows());
  for (int x = 0; x < w; ++x) out[x] = static_cast<float>(sums[static_cast<std::size_t>(x)]) * k;
}
}  // namespace

void strip_profile(ImageView<std::uint16_t> image, const Strip& strip, float scale, float* out) {
  strip_profile_impl(image, strip, scale, out);
}
void strip_profile(ImageView<std::uint8_t> image, const Strip& strip, float scale, float* out) {
  strip_profile_impl(image, strip, scale, out);
}

ProfileStatistics::ProfileStatistics(int width)
    : mean_(static_cast<std::size_t>(width), 0.0), m2_(static_cast<std::size_t>(width), 0.0) {}

void ProfileStatistics::add(const float* p) {
  ++n_;
  const double inv = 1.0 / static_cast<double>(n_);
  for (std::size_t i = 0; i < mean_.size(); ++i) {
    const double d = p[i] - mean_[i];
    mean_[i] += d * inv;
    m2_[i] += d * (p[i] - mean_[i]);
  }
}

std::vector<float> ProfileStatistics::mean() const {
  return std::vector<float>(mean_.begin(), mean_.end());
}

std::vector<float> ProfileStatistics::std_dev() const {
  std::vector<float> s(m2_.size(), 0.0f);
  if (n_ < 2) return s;
  for (std::size_t i = 0; i < s.size(); ++i)
    s[i] = static_cast<float>(std::sqrt(m2_[i] / static_cast<double>(n_)));
  return s;
}

SpaceTimeBins::SpaceTimeBins(std::int64_t expected_frames, int width, int max_rows)
    : expected_(expected_frames),
      width_(width),
      rows_(static_cast<int>(std::min<std::int64_t>(expected_frames, max_rows))),
      sum_(static_cast<std::size_t>(std::max(rows_, 1)) * static_cast<std::size_t>(width), 0.0f),
      count_(static_cast<std::size_t>(std::max(rows_, 1)), 0) {}

void SpaceTimeBins::add(const float* profile) {
  if (rows_ > 0) {
    const int r = static_cast<int>(std::min<std::int64_t>(n_ * rows_ / std::max<std::int64_t>(expected_, 1), rows_ - 1));
    float* row = sum_.data() + static_cast<std::size_t>(r) * static_cast<std::size_t>(width_);
    for (int x = 0; x < width_; ++x) row[x] += profile[x];
    ++count_[static_cast<std::size_t>(r)];
  }
  ++n_;
}

std::vector<float> SpaceTimeBins::values() const {
  std::vector<float> v(static_cast<std::size_t>(std::max(rows_, 0)) * static_cast<std::size_t>(width_));
  for (int r = 0; r < rows_; ++r)
    for (int x = 0; x < width_; ++x) {
      const int c = count_[static_cast<std::size_t>(r)];
      const std::size_t i = static_cast<std::size_t>(r) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(x);
      v[i] = c ? sum_[i] / static_cast<float>(c) : NAN;
    }
  return v;
}

}  // namespace shakelab::vision
