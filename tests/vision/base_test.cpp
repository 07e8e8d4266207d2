// Base plate and wall detection (libvision/src/base.cpp) on kinematic movies with
// known, sub-pixel base motion: particles resting on the plate, a gas above it,
// static side walls, a lighting gradient and sensor noise.
#include "shakelab/vision/base.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "shakelab/vision/synthetic.hpp"
#include "test_support.hpp"

namespace sv = shakelab::vision;

namespace {

struct Movie {
  int width = 400, height = 200;
  double diameter_px = 8;
  double fps = 1000, shake_hz = 27.3, amplitude_px = 12, rest_row = 150;
  int wall_px = 12;          // side walls [0, 12) and [width - 12, width)
  int plate_px = 20;         // plate thickness; background below it
  double noise = 3;          // grey levels
  double gradient_x = 0.15;  // 15 % brighter from left to right
  double gradient_y = 0.10;  // 10 % brighter from bottom to top
  bool plate = true;
  double base_row(double t) const {
    return rest_row - amplitude_px * std::sin(2 * std::numbers::pi * shake_hz * t);
  }
};

// One frame as float in [0, 1]: plate drawn with its area coverage of each pixel
// row (the truth is continuous), particles drawn over it (glass 220 / steel 25, a
// resting layer tangent to the plate with jittered spacing, a second layer on it,
// a few resting and flying particles on the left), walls, gradient, noise, 8 bits.
sv::Image<float> render(const Movie& m, std::int64_t frame, std::uint64_t seed) {
  const double t = frame / m.fps, s = m.base_row(t), r = 0.5 * m.diameter_px;
  sv::Image<std::uint8_t> img(m.width, m.height, 40);
  if (m.plate)
    for (int y = 0; y < m.height; ++y) {
      const double cov = std::clamp(std::min(y + 1.0, s + m.plate_px) - std::max(static_cast<double>(y), s), 0.0, 1.0);
      if (cov <= 0) continue;
      for (int x = 0; x < m.width; ++x) img(x, y) = static_cast<std::uint8_t>(std::lround(40 + cov * (150 - 40)));
    }
  std::mt19937_64 rng(seed);  // same particle layout every frame (moves with the base)
  std::uniform_real_distribution<double> u01(0, 1);
  std::vector<sv::Disk> disks;
  for (double x = m.width * 0.45; x < m.width - m.wall_px - r;) {
    const std::uint8_t level = u01(rng) < 0.5 ? 220 : 25;
    disks.push_back({x, s - r, r, level});
    if (u01(rng) < 0.7) disks.push_back({x + r, s - r - 0.87 * m.diameter_px, r, static_cast<std::uint8_t>(level == 220 ? 25 : 220)});
    x += m.diameter_px * (1.02 + 0.3 * u01(rng));
  }
  for (int k = 0; k < 6; ++k) disks.push_back({m.wall_px + r + 20 + 25 * k, s - r, r, 220});  // resting
  std::mt19937_64 gas(seed + static_cast<std::uint64_t>(frame));
  for (int k = 0; k < 25; ++k)
    disks.push_back({m.wall_px + r + u01(gas) * (0.4 * m.width - m.diameter_px), r + u01(gas) * (s - 4 * m.diameter_px),
                     r, u01(gas) < 0.5 ? std::uint8_t{220} : std::uint8_t{25}});
  sv::draw_disks(img, disks, 1.0);
  for (int y = 0; y < m.height; ++y)
    for (int x = 0; x < m.width; ++x)
      if (x < m.wall_px || x >= m.width - m.wall_px) img(x, y) = 150;
  sv::Image<float> out(m.width, m.height);
  std::normal_distribution<double> noise(0, m.noise);
  std::mt19937_64 nrng(seed * 7919 + static_cast<std::uint64_t>(frame));
  for (int y = 0; y < m.height; ++y)
    for (int x = 0; x < m.width; ++x) {
      const double gain = (1 + m.gradient_x * x / m.width) * (1 + m.gradient_y * (m.height - y) / m.height);
      const double v = std::clamp(std::round(img(x, y) * gain + noise(nrng)), 0.0, 255.0);
      out(x, y) = static_cast<float>(v / 255.0);
    }
  return out;
}

}  // namespace

TEST(Walls, InnerFacesOfStaticWalls) {
  const Movie m;
  const auto img = render(m, 0, 3);
  const auto w = sv::detect_walls(img.view());
  EXPECT_TRUE(w.left_found);
  EXPECT_TRUE(w.right_found);
  EXPECT_EQ(w.left_px, m.wall_px);
  EXPECT_EQ(w.right_px, m.width - m.wall_px);
}

TEST(Base, KinematicMovieRowAmplitudeAndFrequency) {
  const std::uint64_t seed = shakelab::test::test_seed(11);
  const Movie m;
  // 300 frames = 8.2 periods at scale 1; at least 3 periods under the sanitizers.
  const int frames = std::max(110, static_cast<int>(300 * shakelab::test::test_scale()));
  sv::BaseOptions opt;
  std::vector<double> t, rows;
  double worst = 0, min_contrast = 1;
  sv::Walls walls;
  for (int f = 0; f < frames; ++f) {
    const auto img = render(m, f, seed);
    if (f == 0) walls = sv::detect_walls(img.view());
    const auto b = sv::detect_base(img.view(), walls, opt);
    ASSERT_TRUE(b.found) << "frame " << f << ": " << b.reason;
    const double err = b.row_px - m.base_row(f / m.fps);
    min_contrast = std::min(min_contrast, b.contrast_fraction);
    worst = std::max(worst, std::abs(err));
    t.push_back(f / m.fps);
    rows.push_back(b.row_px);
  }
  std::printf("kinematic base: worst row error %.3f px over %d frames, lowest contrast fraction %.3f\n", worst, frames,
              min_contrast);
  // 0.3 px: the bound per frame (a tenth of a typical 3 px particle image).
  EXPECT_LE(worst, 0.3);
  const auto fit = sv::fit_sine(t, rows);
  ASSERT_TRUE(fit.ok) << fit.reason;
  std::printf("fit: A = %.4f px, f = %.5f Hz, phase %.4f rad, offset %.3f px, residual %.3f px\n", fit.amplitude_px,
              fit.frequency_hz, fit.phase_rad, fit.offset_px, fit.residual_px);
  // 1 % and 0.1 %: the bounds on the measured drive.
  EXPECT_NEAR(fit.amplitude_px, m.amplitude_px, 0.01 * m.amplitude_px);
  EXPECT_NEAR(fit.frequency_hz, m.shake_hz, 0.001 * m.shake_hz);
  // row = rest - A sin(w t) = rest + A sin(w t + pi).
  EXPECT_NEAR(std::abs(fit.phase_rad), std::numbers::pi, 0.05);
  EXPECT_NEAR(fit.offset_px, m.rest_row, 0.1);
}

TEST(Base, NoPlateInViewSaysSo) {
  Movie m;
  m.plate = false;
  const auto img = render(m, 0, 5);
  const auto b = sv::detect_base(img.view(), sv::detect_walls(img.view()), {});
  EXPECT_FALSE(b.found) << "found row " << b.row_px << ", contrast fraction " << b.contrast_fraction;
  EXPECT_NE(b.reason.find("no base plate"), std::string::npos) << b.reason;
}

TEST(SineFit, ExactSineAndTooFewSamples) {
  std::vector<double> t, r;
  for (int i = 0; i < 200; ++i) {
    t.push_back(0.3 + i / 500.0);
    r.push_back(80 + 7 * std::sin(2 * std::numbers::pi * 31.7 * t.back() + 1.2));
  }
  const auto f = sv::fit_sine(t, r);
  ASSERT_TRUE(f.ok);
  // Noise-free samples: the fit is exact to rounding (1e-6 relative is loose).
  EXPECT_NEAR(f.frequency_hz, 31.7, 31.7e-6);
  EXPECT_NEAR(f.amplitude_px, 7, 7e-6);
  EXPECT_NEAR(f.phase_rad, 1.2, 1e-5);
  EXPECT_NEAR(f.offset_px, 80, 1e-6);
  EXPECT_LT(f.residual_px, 1e-6);
  EXPECT_FALSE(sv::fit_sine({0, 1, 2}, {1, 2, 3}).ok);
  EXPECT_NEAR(sv::drive_gamma(1e-3, 50), 4 * std::numbers::pi * std::numbers::pi * 1e-3 * 2500 / 9.81, 1e-12);
}
