// The profile file's writer and reader, the CSV, and space-time binning, without
// the CLI.
#include "shakelab/vision/profile_io.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "shakelab/vision/error.hpp"
#include "test_support.hpp"

namespace shakelab::vision {
namespace {

TEST(ProfileWriter, RoundTripsStatisticsAndCoordinates) {
  const auto dir = test::scratch_dir();
  const std::string path = (dir / "p.h5").string();
  {
    H5Writer h5(path);
    h5.write_provenance({"test", "", 100});
    ProfileWriter w(h5, 3, /*particle_diameter_px=*/2.0);
    const float a[3] = {0.0f, 0.5f, 1.0f}, b[3] = {1.0f, 0.5f, 1.0f};
    w.append(a, 7, 0.07);
    w.append(b, 8, 0.08);
    EXPECT_EQ(w.frames(), 2);
    w.finish({{"input", std::string("binarized frames")}, {"particle_diameter_px", 2.0}});
    h5.close();
  }
  const ProfileFile p = read_profile(path);
  EXPECT_EQ(p.x_px, (std::vector<float>{0.5f, 1.5f, 2.5f}));
  EXPECT_FLOAT_EQ(p.mean[0], 0.5f);
  EXPECT_FLOAT_EQ(p.std[0], 0.5f);  // population s.d. of {0, 1}
  EXPECT_FLOAT_EQ(p.std[1], 0.0f);
  EXPECT_TRUE(p.binarized);
  EXPECT_EQ(p.particle_diameter_px, 2.0);
  H5Reader r(path);
  EXPECT_EQ(r.read<float>("/profile/x_d")[2], 1.25f);
  EXPECT_EQ(r.read<std::int64_t>("/profile/frame_index"), (std::vector<std::int64_t>{7, 8}));
  EXPECT_EQ(r.dims("/profile/intensity"), (std::vector<hsize_t>{2, 3}));
  const auto missing = test::undocumented_datasets(path);
  EXPECT_TRUE(missing.empty()) << "not in docs/formats.md: " << ::testing::PrintToString(missing);
}

TEST(ProfileWriter, ReaderRefusesOtherFiles) {
  const auto dir = test::scratch_dir();
  const std::string path = (dir / "other.h5").string();
  {
    H5Writer h5(path);
    h5.write("/x", std::vector<float>{1.0f});
    h5.close();
  }
  try {
    read_profile(path);
    FAIL() << "read a file without /profile";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("other.h5"), std::string::npos) << e.what();
  }
}

TEST(ProfileCsv, HeaderAndRows) {
  const auto dir = test::scratch_dir();
  const std::string path = (dir / "m.csv").string();
  write_profile_csv(path, {0.5f, 1.5f}, 2.0, {0.25f, 0.75f}, {0.0f, 0.1f}, "made by a test");
  std::ifstream f(path);
  std::string l1, l2, l3, l4;
  std::getline(f, l1);
  std::getline(f, l2);
  std::getline(f, l3);
  std::getline(f, l4);
  EXPECT_EQ(l2, "# made by a test");
  EXPECT_EQ(l3, "x_px,x_d,mean,std");
  EXPECT_EQ(l4, "0.5,0.25,0.25,0");
  EXPECT_TRUE(test::list_dir(dir) == std::vector<std::string>{"m.csv"});  // no .partial left
}

TEST(SpaceTimeBins, MeansOfEvenlySpreadFrames) {
  // 6 frames into 3 rows: frames 0-1, 2-3, 4-5.
  SpaceTimeBins st(6, 2, 3);
  for (int k = 0; k < 6; ++k) {
    const float row[2] = {static_cast<float>(k), 1.0f};
    st.add(row);
  }
  const auto v = st.values();
  ASSERT_EQ(v.size(), 6u);
  EXPECT_FLOAT_EQ(v[0], 0.5f);
  EXPECT_FLOAT_EQ(v[2], 2.5f);
  EXPECT_FLOAT_EQ(v[4], 4.5f);
  EXPECT_FLOAT_EQ(v[5], 1.0f);
  // Fewer frames than expected (an interrupted run): empty rows are NaN.
  SpaceTimeBins part(6, 1, 3);
  const float one = 1.0f;
  part.add(&one);
  EXPECT_TRUE(std::isnan(part.values()[2]));
}

}  // namespace
}  // namespace shakelab::vision
