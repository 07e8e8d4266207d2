// Tests of libvision/src/media.cpp: image and video codecs behind the lazily
// loaded module (issue 14). The module must round-trip exactly what cv::imread /
// cv::imwrite would, and be loaded only when a codec is first needed.
#include "shakelab/vision/media.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "test_support.hpp"

namespace media = shakelab::vision::media;

TEST(Media, PngRoundTripThroughTheModule) {
  const std::string path = std::string(SHAKELAB_TEST_TMP_DIR) + "/media_roundtrip.png";
  cv::Mat img(37, 53, CV_16U);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(x * 1000 + y * 7);
  ASSERT_TRUE(media::imwrite(path, img));
  EXPECT_TRUE(media::loaded());
  const cv::Mat back = media::imread(path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(back.type(), CV_16U);
  ASSERT_EQ(back.size(), img.size());
  EXPECT_EQ(cv::countNonZero(back != img), 0);  // lossless: bit-identical
  std::filesystem::remove(path);
}

TEST(Media, UnreadableFilesGiveEmptyResultsAsOpenCv) {
  EXPECT_TRUE(media::imread(std::string(SHAKELAB_TEST_TMP_DIR) + "/no_such_image.png", cv::IMREAD_UNCHANGED).empty());
  media::VideoCapture cap;
  EXPECT_FALSE(cap.open(std::string(SHAKELAB_TEST_TMP_DIR) + "/no_such_movie.mkv", cv::CAP_FFMPEG));
  EXPECT_FALSE(cap.isOpened());
  EXPECT_EQ(media::VideoWriter::fourcc('F', 'F', 'V', '1'), cv::VideoWriter::fourcc('F', 'F', 'V', '1'));
}
