// Tests of libpiv/src/correlator.cpp: the FFT correlation against the direct
// spatial sum, the wrap-order displacement convention (odd sizes included) and the
// sub-pixel estimators.
#include "shakelab/piv/correlator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>
#include <string>

#include "shakelab/vision/error.hpp"
#include "test_support.hpp"

namespace sp = shakelab::piv;

namespace {
// A window with a smooth random pattern (sum of Gaussian blobs) shifted by (sx, sy)
// (periodically, so the circular correlation has an exact peak).
std::vector<float> blobs(int n, double sx, double sy, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, n);
  std::vector<float> w(static_cast<std::size_t>(n) * n, 0.0f);
  for (int k = 0; k < n * n / 12; ++k) {
    const double cx = u(rng), cy = u(rng);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        // periodic distance
        double dx = std::remainder(x - cx - sx, n), dy = std::remainder(y - cy - sy, n);
        w[static_cast<std::size_t>(y) * n + x] += static_cast<float>(std::exp(-(dx * dx + dy * dy) / (2 * 0.7 * 0.7)));
      }
  }
  return w;
}
}  // namespace

class FftVsDirect : public ::testing::TestWithParam<int> {};

TEST_P(FftVsDirect, PlanesAgree) {
  const int n = GetParam();
  const auto seed = shakelab::test::test_seed(11);
  auto a = blobs(n, 0, 0, seed), b = blobs(n, 2, -3, seed);
  std::vector<float> pf(a.size()), pd(a.size());
  sp::FftCorrelator fft(std::make_shared<const sp::FftPlans>(n));
  sp::DirectCorrelator direct(n);
  fft.correlate(a.data(), b.data(), pf.data());
  direct.correlate(a.data(), b.data(), pd.data());
  double maxv = 0;
  for (float v : pd) maxv = std::max(maxv, static_cast<double>(std::abs(v)));
  for (std::size_t k = 0; k < pf.size(); ++k)
    // single-precision FFT round-off: ~1e-6 relative per operation, log2(n^2) stages
    ASSERT_NEAR(pf[k], pd[k], 1e-4 * maxv) << "n=" << n << " k=" << k;
}

// Integer shifts, positive and negative, must come out exactly for every size,
// odd sizes included (no fftshift off-by-one).
TEST_P(FftVsDirect, IntegerShiftsExactForAnySize) {
  const int n = GetParam();
  sp::FftCorrelator fft(std::make_shared<const sp::FftPlans>(n));
  std::vector<float> plane(static_cast<std::size_t>(n) * n);
  const int lim = n / 4;
  for (int s : {-lim, -1, 0, 1, lim}) {
    auto a = blobs(n, 0, 0, 3), b = blobs(n, s, -s, 3);
    fft.correlate(a.data(), b.data(), plane.data());
    for (auto m : {sp::SubpixelMethod::kGauss3, sp::SubpixelMethod::kGauss2d, sp::SubpixelMethod::kParabolic,
                   sp::SubpixelMethod::kCentroid}) {
      const auto p = sp::find_peak(plane.data(), n, m);
      ASSERT_TRUE(p.found);
      // symmetric peak at an integer shift: every estimator gives 0 offset up to
      // float round-off (and blob overlap asymmetry, < 0.02 px here)
      EXPECT_NEAR(p.dx, s, 0.02) << "n=" << n << " method " << sp::to_string(m);
      EXPECT_NEAR(p.dy, -s, 0.02) << "n=" << n << " method " << sp::to_string(m);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Sizes, FftVsDirect, ::testing::Values(8, 15, 16, 17, 24, 31, 32));

TEST(Subpixel, GaussianPeakRecoveredExactlyByGaussFits) {
  // A sampled Gaussian correlation peak at (0.3, -0.2): the Gaussian fits are exact
  // for it by construction; parabolic and centroid are biased towards the integer.
  const int n = 16;
  std::vector<float> plane(static_cast<std::size_t>(n) * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const double dx = (i <= 7 ? i : i - n) - 0.3, dy = (j <= 7 ? j : j - n) + 0.2;
      plane[static_cast<std::size_t>(j) * n + i] = static_cast<float>(std::exp(-(dx * dx + dy * dy) / 2.0));
    }
  for (auto m : {sp::SubpixelMethod::kGauss3, sp::SubpixelMethod::kGauss2d}) {
    const auto p = sp::find_peak(plane.data(), n, m);
    EXPECT_NEAR(p.dx, 0.3, 1e-4) << sp::to_string(m);  // float round-off of ln
    EXPECT_NEAR(p.dy, -0.2, 1e-4) << sp::to_string(m);
  }
  for (auto m : {sp::SubpixelMethod::kParabolic, sp::SubpixelMethod::kCentroid}) {
    const auto p = sp::find_peak(plane.data(), n, m);
    EXPECT_NEAR(p.dx, 0.3, 0.15) << sp::to_string(m);  // right side, approximate
    EXPECT_GT(p.dx, 0.0);
  }
  // An elliptic, tilted peak: only the 2-D fit is exact (Nobach & Honkanen 2005).
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const double dx = (i <= 7 ? i : i - n) - 0.3, dy = (j <= 7 ? j : j - n) + 0.2;
      plane[static_cast<std::size_t>(j) * n + i] =
          static_cast<float>(std::exp(-(dx * dx + 1.2 * dx * dy + dy * dy) / 1.5));
    }
  const auto p = sp::find_peak(plane.data(), n, sp::SubpixelMethod::kGauss2d);
  EXPECT_NEAR(p.dx, 0.3, 1e-4);
  EXPECT_NEAR(p.dy, -0.2, 1e-4);
}

TEST(Subpixel, FlatPlaneHasNoPeak) {
  std::vector<float> plane(256, 0.0f);
  const auto p = sp::find_peak(plane.data(), 16, sp::SubpixelMethod::kGauss3);
  EXPECT_FALSE(p.found);
  EXPECT_FALSE(std::isnan(p.dx));
}

TEST(Subpixel, ParseNamesOption) {
  EXPECT_EQ(sp::parse_subpixel_method("gauss2d", "--subpixel"), sp::SubpixelMethod::kGauss2d);
  try {
    sp::parse_subpixel_method("spline", "--subpixel");
    FAIL();
  } catch (const shakelab::Error& e) {
    EXPECT_NE(std::string(e.what()).find("--subpixel"), std::string::npos);
  }
}

// The fused, scaled peak search of the analysis (find_peak_scaled) against the
// reference it replaces: find_peak on the normalised plane, then the two secondary
// peaks found by zeroing a 5x5 box around each peak so far. Random planes with
// few distinct values would tie; correlation planes of blob windows do not, so the
// results must be identical, bit for bit.
TEST(FindPeakScaled, MatchesNormaliseThenSearch) {
  const auto seed = shakelab::test::test_seed(23);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> shift(-5, 5);
  for (int n : {4, 5, 8, 16, 17, 32}) {
    auto plans = std::make_shared<const sp::FftPlans>(n);
    sp::FftCorrelator corr(plans);
    for (int trial = 0; trial < 20; ++trial) {
      const auto a = blobs(n, 0, 0, seed + 100 * n + trial);
      auto b = blobs(n, shift(rng), shift(rng), seed + 100 * n + trial);
      if (trial % 5 == 4)  // unrelated windows: weak, ambiguous peaks
        b = blobs(n, 0, 0, seed + 7777 + trial);
      std::vector<float> raw(static_cast<std::size_t>(n) * n);
      corr.correlate(a.data(), b.data(), raw.data());
      const float scale = 0.37f / static_cast<float>(n);
      for (auto m : {sp::SubpixelMethod::kGauss3, sp::SubpixelMethod::kGauss2d, sp::SubpixelMethod::kParabolic,
                     sp::SubpixelMethod::kCentroid}) {
        std::vector<float> plane(raw);
        for (auto& q : plane) q *= scale;
        const sp::Peak p0 = sp::find_peak(plane.data(), n, m);
        sp::Peak ref[2];
        sp::Peak prev = p0;
        for (int k = 0; k < 2 && prev.found; ++k) {
          const int cx = static_cast<int>(std::lround(prev.dx)), cy = static_cast<int>(std::lround(prev.dy));
          for (int dy = -2; dy <= 2; ++dy)
            for (int dx = -2; dx <= 2; ++dx)
              plane[static_cast<std::size_t>((((cy + dy) % n + n) % n) * n + (((cx + dx) % n + n) % n))] = 0.0f;
          prev = ref[k] = sp::find_peak(plane.data(), n, m);
        }
        sp::Peak alt[2];
        const sp::Peak p = sp::find_peak_scaled(raw.data(), n, scale, m, alt);
        SCOPED_TRACE("n = " + std::to_string(n) + ", trial " + std::to_string(trial) + ", " + sp::to_string(m));
        EXPECT_EQ(p.found, p0.found);
        EXPECT_EQ(p.dx, p0.dx);
        EXPECT_EQ(p.dy, p0.dy);
        EXPECT_EQ(p.height, p0.height);
        EXPECT_EQ(p.peak_ratio, p0.peak_ratio);
        for (int k = 0; k < 2; ++k) {
          EXPECT_EQ(alt[k].found, ref[k].found) << "alternative " << k;
          if (!ref[k].found) continue;
          EXPECT_EQ(alt[k].dx, ref[k].dx) << "alternative " << k;
          EXPECT_EQ(alt[k].dy, ref[k].dy) << "alternative " << k;
        }
      }
    }
  }
}
