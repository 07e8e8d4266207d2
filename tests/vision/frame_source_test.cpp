#include "shakelab/vision/frame_source.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <opencv2/imgproc.hpp>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "shakelab/vision/hdf5_io.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
namespace sv = shakelab::vision;
using shakelab::test::scratch_dir;

namespace {

// Frame k of the test movies: a bright square at column 4k on a dark background,
// plus the frame number encoded in pixel (0,0) so frames can be identified after
// lossy coding (steps of 20 levels survive MJPEG/H.264, whose errors on a flat
// block stay below 10 levels).
cv::Mat test_frame(int k, int w = 96, int h = 64) {
  cv::Mat m(h, w, CV_8U, cv::Scalar(20));
  cv::rectangle(m, cv::Rect((4 * k) % (w - 16), 20, 16, 16), cv::Scalar(220), cv::FILLED);
  cv::rectangle(m, cv::Rect(0, 0, 8, 8), cv::Scalar(10 + 20 * (k % 12)), cv::FILLED);
  return m;
}

void write_video(const fs::path& p, int fourcc, int frames, bool color = false) {
  cv::VideoWriter w(p.string(), cv::CAP_FFMPEG, fourcc, 1000.0, cv::Size(96, 64), color);
  ASSERT_TRUE(w.isOpened()) << p;
  for (int k = 0; k < frames; ++k) {
    cv::Mat m = test_frame(k);
    if (color) cv::cvtColor(m, m, cv::COLOR_GRAY2BGR);
    w.write(m);
  }
}

int frame_tag(const sv::Frame& f) {  // inverse of the (0,0) encoding
  return static_cast<int>(std::lround((f.pixels(3, 3) - 10) / 20.0));
}

std::string error_of(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const shakelab::Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(FrameSource, ReadsMjpegFfv1AndH264Videos) {
  const auto dir = scratch_dir();
  struct Case {
    const char* name;
    int fourcc;
    bool color;
    int tolerance;  // grey levels: lossless FFV1 exact; MJPEG/H.264 are lossy codecs
  } cases[] = {{"mjpeg.avi", cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), false, 12},
               {"ffv1.mkv", cv::VideoWriter::fourcc('F', 'F', 'V', '1'), false, 0},
               {"h264.mp4", cv::VideoWriter::fourcc('a', 'v', 'c', '1'), true, 12}};
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    write_video(dir / c.name, c.fourcc, 30, c.color);
    auto src = sv::open_movie((dir / c.name).string());
    EXPECT_EQ(src->info().frame_count, 30);
    EXPECT_EQ(src->info().width, 96);
    EXPECT_EQ(src->info().height, 64);
    EXPECT_NEAR(src->info().stored_fps, 1000.0, 1e-6);
    sv::Frame f;
    int n = 0;
    while (src->next(f)) {
      EXPECT_EQ(f.index, n);
      EXPECT_EQ(frame_tag(f), n % 12);
      const cv::Mat want = test_frame(n);
      EXPECT_NEAR(f.pixels(40, 28), want.at<std::uint8_t>(28, 40), c.tolerance);
      ++n;
    }
    EXPECT_EQ(n, 30);
  }
}

TEST(FrameSource, RangeStrideRoiAndFps) {
  const auto dir = scratch_dir();
  write_video(dir / "m.mkv", cv::VideoWriter::fourcc('F', 'F', 'V', '1'), 40);
  sv::SourceOptions opt;
  opt.range = sv::parse_frame_range("5:20:4");
  opt.roi = sv::Rect{2, 1, 50, 30};
  opt.fps = 2000;  // recording rate differs from the stored playback rate
  auto src = sv::open_movie((dir / "m.mkv").string(), opt);
  EXPECT_EQ(src->selected_count(), 4);  // 5, 9, 13, 17
  EXPECT_EQ(src->width(), 50);
  EXPECT_EQ(src->height(), 30);
  sv::Frame f;
  std::vector<std::int64_t> got;
  while (src->next(f)) {
    got.push_back(f.index);
    EXPECT_DOUBLE_EQ(f.time_s, f.index / 2000.0);
    EXPECT_EQ(f.width(), 50);
    EXPECT_EQ(frame_tag(f), static_cast<int>(f.index % 12));  // pixel (3,3) of the ROI = (5,4) full
  }
  EXPECT_EQ(got, (std::vector<std::int64_t>{5, 9, 13, 17}));
}

TEST(FrameSource, SixteenBitTiffSequenceAndPattern) {
  const auto dir = scratch_dir();
  for (int k = 0; k < 5; ++k) {
    cv::Mat m(32, 48, CV_16U, cv::Scalar(1000 + 100 * k));
    m.at<std::uint16_t>(5, 7) = 4095;  // 12-bit maximum
    char name[64];
    std::snprintf(name, sizeof name, "img_%03d.tif", k + 1);
    ASSERT_TRUE(cv::imwrite((dir / name).string(), m));
  }
  for (const std::string& path : {dir.string(), (dir / "img_%03d.tif").string()}) {
    SCOPED_TRACE(path);
    auto src = sv::open_movie(path);
    EXPECT_EQ(src->info().bit_depth, 16);
    EXPECT_EQ(src->info().frame_count, 5);
    sv::Frame f;
    int k = 0;
    while (src->next(f)) {
      EXPECT_EQ(f.pixels(0, 0), 1000 + 100 * k);  // 16-bit values survive exactly
      EXPECT_EQ(f.pixels(7, 5), 4095);
      ++k;
    }
    EXPECT_EQ(k, 5);
  }
}

TEST(FrameSource, SequenceOrderIsNumericNotLexical) {
  const auto dir = scratch_dir();
  for (int k : {1, 2, 10}) {
    cv::Mat m(8, 8, CV_8U, cv::Scalar(k));
    cv::imwrite((dir / ("f" + std::to_string(k) + ".png")).string(), m);
  }
  auto src = sv::open_movie(dir.string());
  sv::Frame f;
  std::vector<int> order;
  while (src->next(f)) order.push_back(f.pixels(0, 0));
  EXPECT_EQ(order, (std::vector<int>{1, 2, 10}));
}

TEST(FrameSource, Hdf5StackUint8AndUint16) {
  const auto dir = scratch_dir();
  {
    sv::H5Writer w((dir / "s8.h5").string());
    std::vector<std::uint8_t> d(3 * 4 * 5);
    for (std::size_t i = 0; i < d.size(); ++i) d[i] = static_cast<std::uint8_t>(i);
    w.write("/frames", d.data(), {3, 4, 5}, {{"fps", 500.0}});
    sv::H5Writer w16((dir / "s16.h5").string());
    std::vector<std::uint16_t> e(2 * 4 * 5, 40000);
    w16.write("/data/movie", e.data(), {2, 4, 5});
  }
  auto a = sv::open_movie((dir / "s8.h5").string());
  EXPECT_EQ(a->info().kind, "hdf5");
  EXPECT_EQ(a->info().frame_count, 3);
  EXPECT_EQ(a->info().width, 5);
  EXPECT_EQ(a->info().height, 4);
  EXPECT_DOUBLE_EQ(a->fps(), 500.0);
  sv::Frame f;
  ASSERT_TRUE(a->next(f));
  ASSERT_TRUE(a->next(f));
  EXPECT_EQ(f.pixels(0, 0), 20);  // frame 1 starts at element 20
  EXPECT_EQ(f.pixels(4, 3), 39);
  auto b = sv::open_movie((dir / "s16.h5").string() + ":/data/movie");
  EXPECT_EQ(b->info().bit_depth, 16);
  ASSERT_TRUE(b->next(f));
  EXPECT_EQ(f.pixels(2, 2), 40000);
  // Without naming the nested dataset, there is no stack at the root.
  EXPECT_NE(error_of([&] { sv::open_movie((dir / "s16.h5").string()); }).find("no frame stack"),
            std::string::npos);
}

// One deflated, shuffled chunk per frame (what shakelab's writers make for real
// frames) is decoded from the chunk check's bytes without a second inflate by HDF5:
// every pixel must match what was written, 8 and 16 bit (a wrong unshuffle or byte
// order would mix the two bytes of each 16-bit value).
TEST(FrameSource, Hdf5OneChunkPerFrameReadsEveryPixel) {
  const auto dir = scratch_dir();
  const int w = 37, h = 23, n = 4;
  auto value16 = [](int k, int y, int x) { return static_cast<std::uint16_t>((k * 7919 + y * 613 + x * 257) & 0xffff); };
  {
    sv::H5Writer w8((dir / "c8.h5").string());
    shakelab::core::H5Appender<std::uint8_t> a8(w8, "/frames", {static_cast<hsize_t>(h), static_cast<hsize_t>(w)}, {}, 1);
    sv::H5Writer w16((dir / "c16.h5").string());
    shakelab::core::H5Appender<std::uint16_t> a16(w16, "/frames", {static_cast<hsize_t>(h), static_cast<hsize_t>(w)}, {},
                                                  1);
    std::vector<std::uint8_t> f8(static_cast<std::size_t>(w * h));
    std::vector<std::uint16_t> f16(f8.size());
    for (int k = 0; k < n; ++k) {
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          f16[static_cast<std::size_t>(y * w + x)] = value16(k, y, x);
          f8[static_cast<std::size_t>(y * w + x)] = static_cast<std::uint8_t>(value16(k, y, x) >> 5);
        }
      a8.append(f8.data());
      a16.append(f16.data());
    }
  }
  for (const bool sixteen : {false, true}) {
    auto src = sv::open_movie((dir / (sixteen ? "c16.h5" : "c8.h5")).string());
    ASSERT_EQ(src->info().frame_count, n);
    sv::Frame f;
    int mismatches = 0;
    for (int k = 0; k < n; ++k) {
      ASSERT_TRUE(src->next(f));
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          const int want = sixteen ? value16(k, y, x) : (value16(k, y, x) >> 5) & 0xff;
          mismatches += f.pixels(x, y) != want;
        }
    }
    EXPECT_EQ(mismatches, 0) << (sixteen ? "16-bit" : "8-bit");
  }
}

TEST(FrameSource, PrefetchDeliversTheSameFramesInOrder) {
  const auto dir = scratch_dir();
  write_video(dir / "m.mkv", cv::VideoWriter::fourcc('F', 'F', 'V', '1'), 25);
  auto direct = sv::open_movie((dir / "m.mkv").string());
  auto ahead = sv::prefetch(sv::open_movie((dir / "m.mkv").string()), 3);
  sv::Frame a, b;
  int n = 0;
  while (direct->next(a)) {
    ASSERT_TRUE(ahead->next(b));
    EXPECT_EQ(a.index, b.index);
    EXPECT_EQ(a.pixels(40, 28), b.pixels(40, 28));
    ++n;
  }
  EXPECT_FALSE(ahead->next(b));
  EXPECT_EQ(n, 25);
}

TEST(FrameSourceErrors, NameTheCulprit) {
  const auto dir = scratch_dir();
  // Missing file.
  EXPECT_NE(error_of([&] { sv::open_movie((dir / "nope.avi").string()); }).find("nope.avi"), std::string::npos);
  // Not a video.
  { std::ofstream(dir / "junk.avi") << "this is not a video file at all"; }
  EXPECT_NE(error_of([&] { sv::open_movie((dir / "junk.avi").string()); }).find("junk.avi"), std::string::npos);
  // Empty file.
  { std::ofstream(dir / "empty.mkv"); }
  EXPECT_NE(error_of([&] { sv::open_movie((dir / "empty.mkv").string()); }).find("empty"), std::string::npos);
  // Zero-frame HDF5 stack.
  {
    sv::H5Writer w((dir / "zero.h5").string());
    std::vector<std::uint8_t> none;
    w.write("/frames", none.data(), {0, 4, 4});
  }
  EXPECT_NE(error_of([&] { sv::open_movie((dir / "zero.h5").string()); }).find("no frames"), std::string::npos);
  // Sequence with a frame of another size, and one of another bit depth.
  fs::create_directory(dir / "seq");
  cv::imwrite((dir / "seq/a1.png").string(), cv::Mat(8, 8, CV_8U, cv::Scalar(1)));
  cv::imwrite((dir / "seq/a2.png").string(), cv::Mat(9, 8, CV_8U, cv::Scalar(1)));
  auto s = sv::open_movie((dir / "seq").string());
  sv::Frame f;
  ASSERT_TRUE(s->next(f));
  const auto msg = error_of([&] { s->next(f); });
  EXPECT_NE(msg.find("a2.png"), std::string::npos) << msg;
  EXPECT_NE(msg.find("8x9"), std::string::npos) << msg;
  fs::create_directory(dir / "seq16");
  cv::imwrite((dir / "seq16/b1.png").string(), cv::Mat(8, 8, CV_8U, cv::Scalar(1)));
  cv::imwrite((dir / "seq16/b2.png").string(), cv::Mat(8, 8, CV_16U, cv::Scalar(1)));
  auto s16 = sv::open_movie((dir / "seq16").string());
  ASSERT_TRUE(s16->next(f));
  EXPECT_NE(error_of([&] { s16->next(f); }).find("16-bit"), std::string::npos);
  // ROI outside the image; range past the end; malformed values.
  write_video(dir / "m.mkv", cv::VideoWriter::fourcc('F', 'F', 'V', '1'), 5);
  sv::SourceOptions opt;
  opt.roi = sv::Rect{90, 0, 20, 10};
  EXPECT_NE(error_of([&] { sv::open_movie((dir / "m.mkv").string(), opt); }).find("SourceOptions::roi"), std::string::npos);
  opt = {};
  opt.range.first = 7;
  EXPECT_NE(error_of([&] { sv::open_movie((dir / "m.mkv").string(), opt); }).find("SourceOptions::range"), std::string::npos);
  EXPECT_NE(error_of([] { sv::parse_frame_range("10:5"); }).find("STOP"), std::string::npos);
  EXPECT_NE(error_of([] { sv::parse_frame_range("a:b"); }).find("'a'"), std::string::npos);
  EXPECT_NE(error_of([] { sv::parse_rect("1,2,3"); }).find("x,y,w,h"), std::string::npos);
}

TEST(FrameSourceErrors, TruncatedVideoFailsOrKeepsTheReadableFrames) {
  const auto dir = scratch_dir();
  const auto path = dir / "cut.avi";
  write_video(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 60);
  fs::resize_file(path, fs::file_size(path) / 2);  // chop the second half off
  auto strict = sv::open_movie(path.string());
  sv::Frame f;
  std::string msg;
  int n = 0;
  try {
    while (strict->next(f)) ++n;
  } catch (const shakelab::Error& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("truncated"), std::string::npos) << "read " << n << " frames, message: " << msg;
  EXPECT_NE(msg.find("cut.avi"), std::string::npos);
  sv::SourceOptions lenient;
  lenient.allow_truncated = true;
  auto src = sv::open_movie(path.string(), lenient);
  n = 0;
  while (src->next(f)) ++n;
  EXPECT_GT(n, 10);  // about half of the 60 frames survive the cut
  EXPECT_LT(n, 60);
  EXPECT_EQ(src->frames_lost(), 60 - n);
}

// --channel (issue 13): a colour image delivers luma or one chosen channel.
TEST(FrameSourceChannel, LumaOrOneColourChannel) {
  const auto dir = shakelab::test::scratch_dir();
  cv::Mat img(4, 6, CV_8UC3, cv::Scalar(10, 200, 240));  // B, G, R: yellow
  const auto file = (dir / "yellow.png").string();
  ASSERT_TRUE(cv::imwrite(file, img));
  const auto value = [&](const char* ch) {
    shakelab::vision::SourceOptions so;
    so.channel = shakelab::vision::parse_channel(ch, "--channel");
    auto src = shakelab::vision::open_movie(file, so);
    shakelab::vision::Frame f;
    EXPECT_TRUE(src->next(f));
    return static_cast<int>(f.pixels(2, 1));
  };
  EXPECT_EQ(value("r"), 240);
  EXPECT_EQ(value("g"), 200);
  EXPECT_EQ(value("b"), 10);
  // BT.601 luma: 0.299 R + 0.587 G + 0.114 B = 190.3 (OpenCV rounds).
  EXPECT_NEAR(value("luma"), 190, 1);
  EXPECT_THROW(shakelab::vision::parse_channel("red", "--channel"), shakelab::Error);
}
