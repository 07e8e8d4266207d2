#pragma once
// The interface of the light image modules (issue 14): grey PNG reading and PNG
// writing on libpng alone (libshakelab_imageio.so), grey TIFF reading on libtiff alone
// (libshakelab_tiffio.so), so that a one-pair `shakelab piv a.png b.png` does not load
// the ~190 libraries of OpenCV's imgcodecs (0.6-0.95 s on the development machine),
// and a PNG pair does not load libtiff and its JPEG/WebP/ZSTD/LZMA/JBIG/LERC codecs
// either. Private to libvision: the loader in src/media.cpp and the modules in
// media/png_module.cpp and media/tiff_module.cpp.
//
// Contract: each function handles only files and images whose result is
// unambiguous (the same pixels cv::imread / cv::imwrite give) and returns
// kNotHandled for everything else (colour images read as grey, palettes,
// transparency, EXIF orientation, odd bit depths, unknown compression, damaged
// files), so that the caller falls back to the full codec module, which then
// decides (and reports) as OpenCV does.
#include <opencv2/core.hpp>

#include <cstddef>
#include <string>
#include <vector>

namespace shakelab::vision::media::detail {

enum ImageIoStatus : int { kNotHandled = 0, kDone = 1 };

struct ImageIoApi {
  int version;  // kImageIoApiVersion
  // Reads `path` with cv::imread's `flags` into `out`: kDone (out filled) or kNotHandled.
  int (*imread)(const std::string& path, int flags, cv::Mat& out);
  // Writes a PNG as cv::imwrite would: kDone, or kNotHandled (nothing left on disk).
  // Null in a module that writes nothing (the TIFF reader).
  int (*imwrite_png)(const std::string& path, const cv::Mat& image, const std::vector<int>& params);
};
inline constexpr int kImageIoApiVersion = 2;
// media::kImwritePngFilterNone (media.hpp; media.cpp checks that the two agree): a
// module that does not know it declines the write, and OpenCV, which ignores it,
// writes the file instead (same pixels).
inline constexpr int kPngFilterNoneParam = 0x53480001;

// Which light module may read a file, from its first bytes (OpenCV decides by
// content too, not by name): the PNG signature (PNG spec. 5.2) or a classic TIFF
// header (II*\0 / MM\0*). Anything else goes straight to the codec module.
enum class ImageKind { kPng, kTiff, kOther };
inline ImageKind image_kind(const unsigned char* sig, std::size_t n) {
  static constexpr unsigned char kPngSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  bool png = n >= 8;
  for (std::size_t i = 0; png && i < 8; ++i) png = sig[i] == kPngSig[i];
  if (png) return ImageKind::kPng;
  if (n >= 4 && ((sig[0] == 'I' && sig[1] == 'I' && sig[2] == 42 && sig[3] == 0) ||
                 (sig[0] == 'M' && sig[1] == 'M' && sig[2] == 0 && sig[3] == 42)))
    return ImageKind::kTiff;
  return ImageKind::kOther;
}

}  // namespace shakelab::vision::media::detail
