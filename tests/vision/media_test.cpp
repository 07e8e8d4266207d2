// Tests of libvision/src/media.cpp: image and video codecs behind the lazily
// loaded modules (issue 14). Both the codec module and the light PNG/TIFF module
// must give exactly what cv::imread / cv::imwrite would, and the codec module must
// be loaded only when a codec is first needed that the light module declines.
#include "shakelab/vision/media.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <random>

#include "test_support.hpp"

namespace media = shakelab::vision::media;

namespace {
std::string tmp(const std::string& name) { return std::string(SHAKELAB_TEST_TMP_DIR) + "/" + name; }

// Random pixels over the full range of the depth (every bit matters for 16-bit).
cv::Mat random_image(int rows, int cols, int type, std::uint64_t seed) {
  cv::Mat m(rows, cols, type);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, CV_MAT_DEPTH(type) == CV_16U ? 65536 : 256);
  return m;
}

void expect_same(const cv::Mat& got, const cv::Mat& want, const std::string& what) {
  SCOPED_TRACE(what);
  ASSERT_EQ(got.empty(), want.empty());
  if (want.empty()) return;
  ASSERT_EQ(got.type(), want.type());
  ASSERT_EQ(got.size(), want.size());
  cv::Mat diff;
  cv::absdiff(got.reshape(1), want.reshape(1), diff);
  EXPECT_EQ(cv::countNonZero(diff), 0);  // lossless formats: bit-identical
}
}  // namespace

TEST(Media, PngRoundTrip) {
  const std::string path = tmp("media_roundtrip.png");
  cv::Mat img(37, 53, CV_16U);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(x * 1000 + y * 7);
  ASSERT_TRUE(media::imwrite(path, img));
  const cv::Mat back = media::imread(path, cv::IMREAD_UNCHANGED);
  expect_same(back, img, "media::imread of media::imwrite");
  // What the light writer wrote, OpenCV reads the same.
  expect_same(cv::imread(path, cv::IMREAD_UNCHANGED), img, "cv::imread of media::imwrite");
  std::filesystem::remove(path);
}

// Every depth / channel / format / flag combination the tools use, and some they do
// not: the light path (or the fallback to the codec module) gives what OpenCV gives.
TEST(Media, ReadsAsOpenCvForEveryFormatAndFlag) {
  const int types[] = {CV_8UC1, CV_16UC1, CV_8UC3, CV_16UC3, CV_8UC4};
  const char* exts[] = {".png", ".tif"};
  const int flags[] = {cv::IMREAD_UNCHANGED, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR, cv::IMREAD_GRAYSCALE,
                       cv::IMREAD_COLOR, cv::IMREAD_ANYDEPTH, cv::IMREAD_GRAYSCALE | cv::IMREAD_IGNORE_ORIENTATION};
  int case_no = 0;
  for (int type : types)
    for (const char* ext : exts) {
      const std::string path = tmp("media_case_" + std::to_string(case_no++) + ext);
      const cv::Mat img = random_image(29, 41, type, 1000 + static_cast<std::uint64_t>(case_no));
      ASSERT_TRUE(cv::imwrite(path, img)) << path;
      for (int f : flags)
        expect_same(media::imread(path, f), cv::imread(path, f),
                    path + " flags " + std::to_string(f) + " type " + std::to_string(type));
      std::filesystem::remove(path);
    }
  // Interlaced and compressed variants OpenCV can write: PNG at level 9, TIFF
  // uncompressed.
  const cv::Mat grey16 = random_image(31, 17, CV_16UC1, 77);
  const std::string p9 = tmp("media_level9.png"), traw = tmp("media_raw.tif");
  ASSERT_TRUE(cv::imwrite(p9, grey16, {cv::IMWRITE_PNG_COMPRESSION, 9}));
  ASSERT_TRUE(cv::imwrite(traw, grey16, {cv::IMWRITE_TIFF_COMPRESSION, 1}));
  for (const auto& p : {p9, traw}) {
    expect_same(media::imread(p, cv::IMREAD_UNCHANGED), grey16, p);
    std::filesystem::remove(p);
  }
}

TEST(Media, WritesPngAsOpenCvReadsIt) {
  const int types[] = {CV_8UC1, CV_16UC1, CV_8UC3, CV_8UC4, CV_16UC3};
  int k = 0;
  for (int type : types) {
    const cv::Mat img = random_image(23, 19, type, 500 + static_cast<std::uint64_t>(k));
    for (const auto& params : {std::vector<int>{}, std::vector<int>{cv::IMWRITE_PNG_COMPRESSION, 6}}) {
      const std::string path = tmp("media_write_" + std::to_string(k++) + ".png");
      ASSERT_TRUE(media::imwrite(path, img, params));
      expect_same(cv::imread(path, cv::IMREAD_UNCHANGED), img, path);
      std::filesystem::remove(path);
    }
  }
}

// A grey PNG pair, as `shakelab piv a.png b.png` reads and writes, never loads the
// ~190 libraries of the codec module. Meaningful in a fresh process (ctest runs each
// test alone); skipped when an earlier test in the same process loaded the module.
TEST(Media, GreyPngNeedsNoCodecModule) {
  if (!media::imageio_available()) GTEST_SKIP() << "libshakelab_imageio.so not found";
  if (media::loaded()) GTEST_SKIP() << "codec module already loaded by an earlier test in this process";
  const std::string path = tmp("media_lazy.png");
  const cv::Mat img = random_image(16, 24, CV_8UC1, 9);
  ASSERT_TRUE(media::imwrite(path, img));
  expect_same(media::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR), img, "grey 8-bit");
  const cv::Mat colour = random_image(16, 24, CV_8UC3, 10);
  ASSERT_TRUE(media::imwrite(tmp("media_lazy_colour.png"), colour));  // the field pictures
  EXPECT_FALSE(media::loaded());
  // A colour file read as grey is the codec module's job (OpenCV's own conversion).
  const cv::Mat grey = media::imread(tmp("media_lazy_colour.png"), cv::IMREAD_GRAYSCALE);
  EXPECT_TRUE(media::loaded());
  expect_same(grey, cv::imread(tmp("media_lazy_colour.png"), cv::IMREAD_GRAYSCALE), "colour as grey");
  std::filesystem::remove(path);
  std::filesystem::remove(tmp("media_lazy_colour.png"));
}

// A grey TIFF goes to the TIFF module (libtiff alone), not to the codec module; a
// PNG never to the TIFF module (tests/tools/startup_test.cpp checks with the loader's
// trace that a PNG pair does not load libtiff at all). Same freshness rule as above.
TEST(Media, GreyTiffNeedsNoCodecModule) {
  if (!media::tiffio_available()) GTEST_SKIP() << "libshakelab_tiffio.so not found";
  if (media::loaded()) GTEST_SKIP() << "codec module already loaded by an earlier test in this process";
  for (int type : {CV_8UC1, CV_16UC1}) {
    const std::string path = tmp("media_lazy_" + std::to_string(type) + ".tif");
    const cv::Mat img = random_image(21, 34, type, 11 + static_cast<std::uint64_t>(type));
    ASSERT_TRUE(cv::imwrite(path, img));  // OpenCV's own writer, in this process
    expect_same(media::imread(path, cv::IMREAD_UNCHANGED), img, path);
    std::filesystem::remove(path);
  }
  EXPECT_FALSE(media::loaded());
}

// The kind of a file is decided by its first bytes, not by its name, as OpenCV does:
// a PNG named .tif and a TIFF named .png read as what they are.
TEST(Media, FormatByContentNotByName) {
  const cv::Mat img = random_image(13, 27, CV_16UC1, 21);
  const std::string png_as_tif = tmp("media_png_named.tif"), tif_as_png = tmp("media_tif_named.png");
  ASSERT_TRUE(cv::imwrite(tmp("media_src.png"), img));
  ASSERT_TRUE(cv::imwrite(tmp("media_src.tif"), img));
  std::filesystem::rename(tmp("media_src.png"), png_as_tif);
  std::filesystem::rename(tmp("media_src.tif"), tif_as_png);
  for (const auto& p : {png_as_tif, tif_as_png}) {
    expect_same(media::imread(p, cv::IMREAD_UNCHANGED), img, p);
    expect_same(media::imread(p, cv::IMREAD_UNCHANGED), cv::imread(p, cv::IMREAD_UNCHANGED), p + " as OpenCV");
    std::filesystem::remove(p);
  }
}

TEST(Media, UnreadableFilesGiveEmptyResultsAsOpenCv) {
  EXPECT_TRUE(media::imread(tmp("no_such_image.png"), cv::IMREAD_UNCHANGED).empty());
  // A truncated PNG: declined by the light reader, reported empty by OpenCV.
  const std::string cut = tmp("media_truncated.png");
  ASSERT_TRUE(cv::imwrite(cut, random_image(64, 64, CV_16UC1, 3)));
  std::filesystem::resize_file(cut, 200);
  expect_same(media::imread(cut, cv::IMREAD_UNCHANGED), cv::imread(cut, cv::IMREAD_UNCHANGED), "truncated");
  std::filesystem::remove(cut);
  EXPECT_FALSE(media::imwrite(tmp("no_such_dir/x.png"), random_image(4, 4, CV_8UC1, 1)));
  media::VideoCapture cap;
  EXPECT_FALSE(cap.open(tmp("no_such_movie.mkv"), cv::CAP_FFMPEG));
  EXPECT_FALSE(cap.isOpened());
  EXPECT_EQ(media::VideoWriter::fourcc('F', 'F', 'V', '1'), cv::VideoWriter::fourcc('F', 'F', 'V', '1'));
}
