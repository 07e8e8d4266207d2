#include "shakelab/vision/binarize.hpp"

#include <gtest/gtest.h>

#include <random>

#include "test_support.hpp"

namespace sv = shakelab::vision;

TEST(Otsu, SplitsTwoSeparatedModesInTheValley) {
  // Two modes at 40 and 200 with spread 10: the optimal two-class split lies in the
  // empty valley; Otsu's between-class variance is flat there, and we return its
  // middle, so the threshold must be near (40+200)/2 within the valley width.
  const auto seed = shakelab::test::test_seed(7);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> dark(40, 10), bright(200, 10);
  sv::Image<std::uint16_t> img(200, 100);
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x) {
      const double v = (x < 120) ? dark(rng) : bright(rng);
      img(x, y) = static_cast<std::uint16_t>(std::clamp(v, 0.0, 255.0));
    }
  const int t = sv::otsu_level(sv::histogram(img.view(), 8));
  EXPECT_GT(t, 90);   // above the dark mode's 5 sigma tail
  EXPECT_LT(t, 150);  // below the bright mode's 5 sigma tail
  sv::Image<std::uint8_t> bin;
  sv::BinarizeOptions opt;
  sv::binarize(img.view(), 8, opt, bin);
  int wrong = 0;
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x) wrong += (bin(x, y) == 255) != (x >= 120);
  EXPECT_EQ(wrong, 0);
}

TEST(Otsu, UnequalClassesStillSeparate) {
  // 5 % bright pixels (sparse particles): the level must still fall between modes.
  std::vector<std::uint64_t> h(256, 0);
  h[30] = 9500;
  h[220] = 500;
  const int t = sv::otsu_level(h);
  EXPECT_GE(t, 30);
  EXPECT_LT(t, 220);
}

TEST(Otsu, SixteenBitImage) {
  // 12-bit data in a 16-bit image: the histogram has 4096 bins.
  sv::Image<std::uint16_t> img(64, 64, 100);
  for (int y = 0; y < 64; ++y)
    for (int x = 32; x < 64; ++x) img(x, y) = 3000;
  const int t = sv::otsu_level(sv::histogram(img.view(), 12));
  EXPECT_GE(t, 100);
  EXPECT_LT(t, 3000);
}

TEST(Binarize, FixedLevelAndInvert) {
  sv::Image<std::uint16_t> img(4, 1);
  img(0, 0) = 10;
  img(1, 0) = 100;
  img(2, 0) = 200;
  img(3, 0) = 250;
  sv::BinarizeOptions opt;
  opt.method = sv::ThresholdMethod::kFixed;
  opt.level = 0.5;  // 127.5 grey levels
  sv::Image<std::uint8_t> bin;
  sv::binarize(img.view(), 8, opt, bin);
  EXPECT_EQ(bin(0, 0), 0);
  EXPECT_EQ(bin(1, 0), 0);
  EXPECT_EQ(bin(2, 0), 255);
  opt.invert = true;
  sv::binarize(img.view(), 8, opt, bin);
  EXPECT_EQ(bin(0, 0), 255);
  EXPECT_EQ(bin(3, 0), 0);
}

TEST(Binarize, AdaptiveFollowsAnIlluminationGradient) {
  // Particles on a background that brightens left to right: no global level
  // separates them, the local-mean method does.
  sv::Image<std::uint16_t> img(200, 50);
  for (int y = 0; y < 50; ++y)
    for (int x = 0; x < 200; ++x) img(x, y) = static_cast<std::uint16_t>(20 + x);  // 20..219
  for (int cx : {20, 100, 180}) {
    for (int y = 20; y < 26; ++y)
      for (int x = cx - 3; x < cx + 3; ++x) img(x, y) = static_cast<std::uint16_t>(img(x, y) + 30);
  }
  sv::BinarizeOptions opt;
  opt.method = sv::ThresholdMethod::kAdaptive;
  opt.block_px = 31;
  opt.offset = 0.04;  // 10 grey levels: above the ~0 local slope, below the +30 step
  sv::Image<std::uint8_t> bin;
  sv::binarize(img.view(), 8, opt, bin);
  for (int cx : {20, 100, 180}) EXPECT_EQ(bin(cx, 22), 255) << cx;
  EXPECT_EQ(bin(60, 10), 0);
  EXPECT_EQ(bin(150, 40), 0);
}

TEST(Binarize, OptionsAreValidatedWithTheirNames) {
  sv::BinarizeOptions opt;
  opt.method = sv::ThresholdMethod::kFixed;
  opt.level = 1.5;
  try {
    opt.validate();
    FAIL() << "expected an error";
  } catch (const shakelab::Error& e) {
    EXPECT_NE(std::string(e.what()).find("BinarizeOptions::level = 1.5"), std::string::npos) << e.what();
  }
  opt = {};
  opt.method = sv::ThresholdMethod::kAdaptive;
  opt.block_px = 10;
  EXPECT_THROW(opt.validate(), shakelab::Error);
  EXPECT_THROW(sv::parse_threshold_method("otsuu"), shakelab::Error);
}

TEST(Background, MovingDiskOverStaticSceneIsRecovered) {
  // A static scene (gradient + a bright wall) and a disk that moves: the median over
  // frames in which the disk never covers a pixel more than half the time is the
  // scene itself, and |frame - background| isolates the disk exactly.
  const int w = 120, h = 40, n = 9;
  std::vector<sv::Image<std::uint16_t>> frames;
  auto scene = [&](int x, int y) { return static_cast<std::uint16_t>(x < 10 ? 200 : 30 + y); };
  for (int k = 0; k < n; ++k) {
    sv::Image<std::uint16_t> f(w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) f(x, y) = scene(x, y);
    const int cx = 20 + 10 * k, cy = 20;
    for (int y = cy - 4; y <= cy + 4; ++y)
      for (int x = cx - 4; x <= cx + 4; ++x)
        if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= 16) f(x, y) = 250;
    frames.push_back(std::move(f));
  }
  const auto bg = sv::median_image(frames);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) ASSERT_EQ(bg(x, y), scene(x, y)) << x << "," << y;
  sv::Image<std::uint16_t> diff;
  sv::subtract_background(frames[4].view(), bg.view(), diff);
  sv::Image<std::uint8_t> bin;
  sv::binarize(diff.view(), 8, {}, bin);
  int on = 0;
  for (std::size_t i = 0; i < bin.size(); ++i) on += bin.data()[i] != 0;
  EXPECT_EQ(on, 49);  // lattice points with dx^2+dy^2 <= 16: 49
  EXPECT_EQ(bin(60, 20), 255);
  EXPECT_EQ(bin(5, 5), 0);  // the static wall vanished
}

TEST(FrameBinarizer, SubtractsTheBackgroundThenThresholds) {
  // Same frame through the helper and through the two free functions: identical.
  sv::Image<std::uint16_t> bg(32, 8, 100);
  sv::Frame f;
  f.bit_depth = 8;
  f.pixels = sv::Image<std::uint16_t>(32, 8, 100);
  for (int x = 10; x < 14; ++x) f.pixels(x, 4) = 240;
  sv::FrameBinarizer with_bg({}, bg);
  const auto& a = with_bg.binarize(f);
  sv::Image<std::uint16_t> diff;
  sv::subtract_background(f.pixels.view(), bg.view(), diff);
  sv::Image<std::uint8_t> b;
  sv::binarize(diff.view(), 8, {}, b);
  for (std::size_t i = 0; i < b.size(); ++i) ASSERT_EQ(a.data()[i], b.data()[i]);
  EXPECT_EQ(a(11, 4), 255);
  EXPECT_EQ(a(0, 0), 0);
  sv::FrameBinarizer without_bg({});
  EXPECT_EQ(without_bg.prepare(f).data(), f.pixels.data());  // no copy without a background
  sv::BinarizeOptions bad;
  bad.open_radius_px = -1;
  EXPECT_THROW(sv::FrameBinarizer{bad}, shakelab::Error);
}
