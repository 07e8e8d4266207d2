#pragma once
// One grayscale movie frame.
#include <cstdint>

#include "shakelab/vision/image.hpp"

namespace shakelab::vision {

// Pixels are stored as 16-bit whatever the source depth, so 8-, 10-, 12- and
// 16-bit recordings go through one code path; bit_depth says which values occur
// (maximum level = 2^bit_depth - 1).
struct Frame {
  std::int64_t index = 0;  // frame number in the source file (0-based)
  double time_s = 0.0;     // index / recording fps (0 when the rate is unknown)
  int bit_depth = 8;
  Image<std::uint16_t> pixels;

  int width() const { return pixels.width(); }
  int height() const { return pixels.height(); }
  double max_level() const { return static_cast<double>((1u << bit_depth) - 1u); }
};

}  // namespace shakelab::vision
