// Tests of libpiv/src/field.cpp: outlier detection (normalised median test, peak
// ratio, correlation, global limit), replacement, masks, derived fields.
#include "shakelab/piv/field.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace sp = shakelab::piv;

namespace {
// A smooth 7x7 field u = 0.1 x, v = -0.05 y with good peaks.
sp::VectorField smooth_field() {
  sp::VectorField f;
  f.resize(7, 7);
  for (int i = 0; i < 7; ++i) {
    f.x_px.push_back(8.0 * i + 8);
    f.y_px.push_back(8.0 * i + 8);
  }
  f.step_px = 8;
  for (int iy = 0; iy < 7; ++iy)
    for (int ix = 0; ix < 7; ++ix) {
      f.u[f.at(ix, iy)] = 0.1f * ix;
      f.v[f.at(ix, iy)] = -0.05f * iy;
      f.peak_ratio[f.at(ix, iy)] = 3.0f;
      f.correlation[f.at(ix, iy)] = 0.8f;
    }
  return f;
}
}  // namespace

TEST(Validation, MedianTestFlagsOnlyTheSpikeAndReplacesIt) {
  auto f = smooth_field();
  f.u[f.at(3, 3)] += 1.5f;  // 1.5 px spike: residual 1.5 / (0.1 + 0.1) = 7.5 > 2
  sp::ValidationOptions opt;
  EXPECT_EQ(sp::detect_outliers(f, opt), 1u);
  EXPECT_EQ(f.flag[f.at(3, 3)], sp::Flag::kInvalid);
  EXPECT_EQ(f.count(sp::Flag::kValid), 48u);
  sp::replace_outliers(f, opt);
  EXPECT_EQ(f.flag[f.at(3, 3)], sp::Flag::kReplaced);
  EXPECT_NEAR(f.u[f.at(3, 3)], 0.3, 1e-6);  // median of the neighbours 0.2, 0.3, 0.4
}

TEST(Validation, PeakRatioCorrelationAndGlobalLimit) {
  auto f = smooth_field();
  f.peak_ratio[f.at(1, 1)] = 1.05f;   // below 1.1
  f.correlation[f.at(5, 5)] = 0.05f;  // below 0.1
  f.u[f.at(6, 0)] = 9.0f;             // beyond the limit below (and a spike)
  sp::ValidationOptions opt;
  opt.max_displacement_px = 5;
  opt.median_test = false;
  EXPECT_EQ(sp::detect_outliers(f, opt), 3u);
  EXPECT_EQ(f.flag[f.at(1, 1)], sp::Flag::kInvalid);
  EXPECT_EQ(f.flag[f.at(5, 5)], sp::Flag::kInvalid);
  EXPECT_EQ(f.flag[f.at(6, 0)], sp::Flag::kInvalid);
  EXPECT_EQ(f.u[f.at(6, 0)], 0.0f);  // invalid vectors carry 0, never NaN
}

TEST(Validation, MaskedIsNeverUsedNorFilled) {
  auto f = smooth_field();
  for (int iy = 0; iy < 7; ++iy) {
    f.flag[f.at(0, iy)] = sp::Flag::kMasked;
    f.u[f.at(0, iy)] = 0;
  }
  f.flag[f.at(1, 3)] = sp::Flag::kInvalid;
  sp::ValidationOptions opt;
  sp::detect_outliers(f, opt);
  sp::replace_outliers(f, opt);
  for (int iy = 0; iy < 7; ++iy) EXPECT_EQ(f.flag[f.at(0, iy)], sp::Flag::kMasked);
  EXPECT_EQ(f.flag[f.at(1, 3)], sp::Flag::kReplaced);
  // Median of the valid neighbours {0.1, 0.1, 0.2, 0.2, 0.2} = 0.2; with the three
  // masked zeros it would have been 0.1.
  EXPECT_NEAR(f.u[f.at(1, 3)], 0.2, 1e-6);
  // A hole wider than one ring stays invalid: nothing is propagated.
  auto g = smooth_field();
  for (int iy = 1; iy < 6; ++iy)
    for (int ix = 1; ix < 6; ++ix) g.flag[g.at(ix, iy)] = sp::Flag::kInvalid;
  sp::replace_outliers(g, opt);
  EXPECT_EQ(g.flag[g.at(3, 3)], sp::Flag::kInvalid);
  EXPECT_EQ(g.flag[g.at(1, 1)], sp::Flag::kReplaced);
}

TEST(Derived, VorticityAndDivergenceOfLinearFields) {
  auto f = smooth_field();  // du/dx = 0.1/8, dv/dy = -0.05/8 per px
  const auto d = sp::divergence(f), w = sp::vorticity(f);
  EXPECT_NEAR(d[f.at(3, 3)], (0.1 - 0.05) / 8, 1e-6);
  EXPECT_NEAR(w[f.at(3, 3)], 0.0, 1e-6);
  EXPECT_NEAR(sp::speed(f)[f.at(3, 4)], std::hypot(0.3, 0.2), 1e-6);
}
