#include "shakelab/vision/profile.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "shakelab/vision/error.hpp"

namespace sv = shakelab::vision;

TEST(StripProfile, EqualsHandComputedColumnMeans) {
  sv::Image<std::uint16_t> img(3, 5);
  // column values by row: rows 1..3 form the strip
  const std::uint16_t v[5][3] = {{9, 9, 9}, {1, 10, 100}, {2, 20, 200}, {3, 30, 255}, {9, 9, 9}};
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 3; ++x) img(x, y) = v[y][x];
  std::vector<float> p(3);
  sv::strip_profile(img.view(), {1, 4}, 1.0f, p.data());
  EXPECT_FLOAT_EQ(p[0], 2.0f);
  EXPECT_FLOAT_EQ(p[1], 20.0f);
  EXPECT_FLOAT_EQ(p[2], 555.0f / 3.0f);
  sv::strip_profile(img.view(), {1, 4}, 1.0f / 255.0f, p.data());
  EXPECT_NEAR(p[2], 555.0 / 3.0 / 255.0, 1e-6);
}

TEST(StripProfile, DiametersAboveTheBaseMapToRows) {
  // Base at row 950, d = 10 px; centre 1 d above the base (row 940), 2 d high:
  // rows 930..950.
  const auto s = sv::to_pixels({10.0, 950.0, 1.0, 2.0});
  EXPECT_EQ(s.row_begin, 930);
  EXPECT_EQ(s.row_end, 950);
  EXPECT_THROW(sv::check_strip({1000, 1020}, 1016, "--strip-y"), shakelab::Error);
  try {
    sv::check_strip({-5, 10}, 100, "--strip-y");
  } catch (const shakelab::Error& e) {
    EXPECT_NE(std::string(e.what()).find("--strip-y"), std::string::npos);
  }
}

TEST(ProfileStatistics, MeanAndStdOverFrames) {
  sv::ProfileStatistics st(2);
  const float a[2] = {1, 10}, b[2] = {3, 10}, c[2] = {5, 10};
  st.add(a);
  st.add(b);
  st.add(c);
  EXPECT_EQ(st.count(), 3);
  EXPECT_NEAR(st.mean()[0], 3.0, 1e-6);
  EXPECT_NEAR(st.std_dev()[0], std::sqrt(8.0 / 3.0), 1e-6);  // population s.d.
  EXPECT_NEAR(st.std_dev()[1], 0.0, 1e-6);
}
