// The PIV field picture (tools/piv_picture.cpp): size and content, so that speed
// work on the drawing cannot silently drop arrows, markers or the vorticity panel.
#include "piv_picture.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "shakelab/tools/plot.hpp"
#include "shakelab/vision/media.hpp"
#include "test_support.hpp"

namespace shakelab::tools {
namespace {

// A 128 x 128 frame (a horizontal ramp) and a 15 x 15 field on an 8 px grid: a solid
// rotation (non-zero vorticity) with one invalid and one masked vector.
struct Case {
  piv::FloatImage frame{128, 128};
  piv::VectorField f;
  Case() {
    for (int y = 0; y < 128; ++y)
      for (int x = 0; x < 128; ++x) frame(x, y) = static_cast<float>(x);
    f.resize(15, 15);
    f.window_px = 16;
    f.step_px = 8;
    f.x_px.resize(15);
    f.y_px.resize(15);
    for (int i = 0; i < 15; ++i) f.x_px[i] = f.y_px[i] = 8.0 + 8.0 * i;
    for (int iy = 0; iy < 15; ++iy)
      for (int ix = 0; ix < 15; ++ix) {
        const std::size_t i = f.at(ix, iy);
        f.u[i] = -0.05f * static_cast<float>(f.y_px[iy] - 64);
        f.v[i] = 0.05f * static_cast<float>(f.x_px[ix] - 64);
        f.flag[i] = piv::Flag::kValid;
      }
    f.flag[f.at(3, 3)] = piv::Flag::kInvalid;
    f.u[f.at(3, 3)] = f.v[f.at(3, 3)] = 0;
    f.flag[f.at(10, 10)] = piv::Flag::kMasked;
    f.u[f.at(10, 10)] = f.v[f.at(10, 10)] = 0;
  }
};

bool is_grey(const cv::Vec3b& p) { return p[0] == p[1] && p[1] == p[2]; }

TEST(PivPicture, SizeAndContent) {
  const Case c;
  const cv::Mat img = render_field(c.frame, c.f, "test pair", 0.0);
  ASSERT_EQ(img.type(), CV_8UC3);
  // Zoom is clamp(900 / 128, 0.25, 4) = 4: a 512 px frame below a 60 px title band,
  // then the vorticity map scaled to the same height on the right.
  EXPECT_EQ(img.rows, 512 + 60);
  ASSERT_GT(img.cols, 512 + 100);
  const cv::Mat frame_part = img(cv::Rect(0, 60, 512, 512));
  // Dimmed frame: the grey ramp spans 40 .. 180; arrows (viridis) are coloured.
  int coloured = 0;
  for (int y = 0; y < frame_part.rows; ++y)
    for (int x = 0; x < frame_part.cols; ++x)
      if (!is_grey(frame_part.at<cv::Vec3b>(y, x))) ++coloured;
  // 223 arrows of 2 px width and up to ~30 px length; far fewer coloured pixels
  // would mean arrows are missing, all of them would mean the frame is lost.
  EXPECT_GT(coloured, 223 * 20);
  EXPECT_LT(coloured, 512 * 512 / 2);
  // The invalid vector's red tilted cross at (32, 32) * 4 (BGR 60, 60, 230).
  bool red = false;
  for (int dy = -3; dy <= 3; ++dy)
    for (int dx = -3; dx <= 3; ++dx) {
      const auto p = frame_part.at<cv::Vec3b>(128 + dy, 128 + dx);
      red = red || (p[2] > 200 && p[0] < 100 && p[1] < 100);
    }
  EXPECT_TRUE(red);
  // The masked vector draws nothing: around (88, 88) * 4 only the dimmed frame
  // (arrows of neighbours are >= 32 screen px away at their start, and point
  // tangentially, so a 3 px box at the centre stays grey).
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) EXPECT_TRUE(is_grey(frame_part.at<cv::Vec3b>(352 + dy, 352 + dx)));
  // Vorticity panel: a uniform rotation is one colour over the map, plus the colour
  // bar, which must show many distinct colours (one per row).
  const cv::Mat right = img(cv::Rect(512, 0, img.cols - 512, img.rows));
  std::set<int> colours;
  for (int y = 0; y < right.rows; ++y)
    for (int x = 0; x < right.cols; ++x) {
      const auto p = right.at<cv::Vec3b>(y, x);
      if (!is_grey(p)) colours.insert(p[0] << 16 | p[1] << 8 | p[2]);
    }
  EXPECT_GT(colours.size(), 100u);
}


// The pictures' cheaper PNG encoding (unfiltered rows, zlib level 1, default
// strategy) stores the pixels exactly, as the data encoding of write_frame_png
// does: both files decode to the drawn picture, bit for bit, and the picture's file
// is the smaller one (flat colour compresses better unfiltered).
TEST(PivPicture, PngEncodingsKeepEveryPixel) {
  const Case c;
  const cv::Mat img = render_field(c.frame, c.f, "test pair", 0.0);
  const auto dir = shakelab::test::scratch_dir();
  const std::string picture = (dir / "picture.png").string(), frame = (dir / "frame.png").string();
  write_png(picture, img);
  write_frame_png(frame, img);
  for (const auto& path : {picture, frame}) {
    const cv::Mat back = vision::media::imread(path, cv::IMREAD_UNCHANGED);
    ASSERT_EQ(back.size(), img.size()) << path;
    ASSERT_EQ(back.type(), img.type()) << path;
    EXPECT_EQ(cv::norm(back, img, cv::NORM_INF), 0.0) << path;
  }
  EXPECT_LT(std::filesystem::file_size(picture), std::filesystem::file_size(frame));
}

}  // namespace
}  // namespace shakelab::tools
