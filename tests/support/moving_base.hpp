#pragma once
// Frames of a vibrated cell reduced to its base: a bright plate whose top is at row
// top_row - z(t), z = R sin(2 pi f t + phase), with linear ramps at its edges so
// that sub-pixel shifts show. Known motion for base-phase and drive tests.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "shakelab/vision/frame.hpp"

namespace shakelab::test {

inline std::vector<vision::Frame> moving_base(int n, double fps, double f_hz, double amplitude_px, double phase_rad,
                                              int width = 16, int height = 80, double top_row = 40) {
  std::vector<vision::Frame> frames;
  for (int k = 0; k < n; ++k) {
    vision::Frame fr;
    fr.index = k;
    fr.time_s = k / fps;
    fr.bit_depth = 8;
    fr.pixels = vision::Image<std::uint16_t>(width, height, 20);
    const double z = amplitude_px * std::sin(2 * std::numbers::pi * f_hz * fr.time_s + phase_rad);
    const double top = top_row - z, bottom = top + 10;
    for (int y = 0; y < height; ++y) {
      const double cover = std::clamp(std::min(y + 1 - top, bottom - y), 0.0, 1.0);
      for (int x = 0; x < width; ++x) fr.pixels(x, y) = static_cast<std::uint16_t>(20 + 200 * cover);
    }
    frames.push_back(std::move(fr));
  }
  return frames;
}

}  // namespace shakelab::test
