#pragma once
// The interface of libshakelab_imageio.so, the light PNG/TIFF module (issue 14):
// grey PNG and TIFF reading and PNG writing on libpng and libtiff alone, so that a
// one-pair `shakelab piv a.png b.png` does not load the ~190 libraries of OpenCV's
// imgcodecs (0.6-0.95 s on the development machine). Private to libvision: the
// loader in src/media.cpp and the module in media/imageio_module.cpp.
//
// Contract: each function handles only files and images whose result is
// unambiguous (the same pixels cv::imread / cv::imwrite give) and returns
// kNotHandled for everything else (colour images read as grey, palettes,
// transparency, EXIF orientation, odd bit depths, unknown compression, damaged
// files), so that the caller falls back to the full codec module, which then
// decides (and reports) as OpenCV does.
#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace shakelab::vision::media::detail {

enum ImageIoStatus : int { kNotHandled = 0, kDone = 1 };

struct ImageIoApi {
  int version;  // kImageIoApiVersion
  // Reads `path` with cv::imread's `flags` into `out`: kDone (out filled) or kNotHandled.
  int (*imread)(const std::string& path, int flags, cv::Mat& out);
  // Writes a PNG as cv::imwrite would: kDone, or kNotHandled (nothing left on disk).
  int (*imwrite_png)(const std::string& path, const cv::Mat& image, const std::vector<int>& params);
};
inline constexpr int kImageIoApiVersion = 1;

}  // namespace shakelab::vision::media::detail
