// Metadata honesty on real-world inputs (issue 13): a frame rate is never invented,
// a folder of mixed-size images is reported by `info`.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "test_support.hpp"

namespace {

void write_png(const std::filesystem::path& p, int w, int h, int level) {
  ASSERT_TRUE(cv::imwrite(p.string(), cv::Mat(h, w, CV_8UC1, cv::Scalar(level))));
}

}  // namespace

TEST(MetadataCli, BinarizeDoesNotInventAFrameRate) {
  const auto dir = shakelab::test::scratch_dir();
  const auto frames = dir / "frames";
  std::filesystem::create_directories(frames);
  for (int i = 0; i < 4; ++i) write_png(frames / ("f_" + std::to_string(i) + ".png"), 64, 48, 40 * i);
  // A video must store a rate: without one the command says so and leaves nothing.
  const auto mkv = dir / "b.mkv";
  auto r = shakelab::test::run_cli({"binarize", frames.string(), "-o", mkv.string(), "-q"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("no frame rate"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(mkv));
  // An HDF5 stack keeps the rate unknown, and symmetry stops as on the original.
  const auto h5 = dir / "b.h5";
  r = shakelab::test::run_cli({"binarize", frames.string(), "-o", h5.string(), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = shakelab::test::run_cli({"info", h5.string()});
  EXPECT_NE(r.output.find("stored rate:  none"), std::string::npos) << r.output;
  // With --fps the video is written at that rate.
  r = shakelab::test::run_cli({"binarize", frames.string(), "--fps", "500", "-o", mkv.string(), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = shakelab::test::run_cli({"info", mkv.string()});
  EXPECT_NE(r.output.find("500"), std::string::npos) << r.output;
}

TEST(MetadataCli, InfoReportsMixedImageSizes) {
  const auto dir = shakelab::test::scratch_dir();
  write_png(dir / "a_0.png", 64, 48, 10);
  write_png(dir / "a_1.png", 64, 48, 20);
  write_png(dir / "a_2.png", 80, 48, 30);
  auto r = shakelab::test::run_cli({"info", dir.string()});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("MIXED"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("a_2.png"), std::string::npos) << r.output;
  std::filesystem::remove(dir / "a_2.png");
  r = shakelab::test::run_cli({"info", dir.string()});
  EXPECT_NE(r.output.find("all 2 images 64 x 48 px"), std::string::npos) << r.output;
}
