// libshakelab_tiffio.so: grey TIFF reading on libtiff alone (see imageio_api.hpp for
// the contract and why it exists). A module of its own, apart from the PNG one,
// because libtiff brings its codecs' libraries (JPEG, WebP, ZSTD, LZMA, JBIG, LERC,
// libdeflate): a PNG pair, the common case, does not load them. Mirrors what OpenCV
// 4.6's TIFF codec (Debian 12) does for the files it accepts, and declines the rest.
#include <tiffio.h>

#include <cstdarg>
#include <cstdint>
#include <mutex>

#include "imageio_api.hpp"
#include "imageio_common.hpp"

namespace {
namespace d = shakelab::vision::media::detail;
using d::flags_allow;

void tiff_quiet(const char*, const char*, va_list) {}

int read_tiff(const std::string& path, int flags, cv::Mat& out) {
  // libtiff prints warnings (unknown tags, ...) and errors to stderr by default;
  // anything that fails here is declined and OpenCV reports it.
  static std::once_flag quiet;
  std::call_once(quiet, [] {
    TIFFSetWarningHandler(&tiff_quiet);
    TIFFSetErrorHandler(&tiff_quiet);
  });
  TIFF* t = TIFFOpen(path.c_str(), "r");
  if (!t) return d::kNotHandled;
  int status = d::kNotHandled;
  std::uint32_t w = 0, h = 0;
  std::uint16_t spp = 1, bits = 1, format = SAMPLEFORMAT_UINT, photometric = 0, orientation = ORIENTATION_TOPLEFT,
                compression = COMPRESSION_NONE;
  const bool ok = TIFFGetField(t, TIFFTAG_IMAGEWIDTH, &w) == 1 && TIFFGetField(t, TIFFTAG_IMAGELENGTH, &h) == 1 &&
                  TIFFGetField(t, TIFFTAG_PHOTOMETRIC, &photometric) == 1;
  TIFFGetFieldDefaulted(t, TIFFTAG_SAMPLESPERPIXEL, &spp);
  TIFFGetFieldDefaulted(t, TIFFTAG_BITSPERSAMPLE, &bits);
  TIFFGetFieldDefaulted(t, TIFFTAG_SAMPLEFORMAT, &format);
  TIFFGetFieldDefaulted(t, TIFFTAG_COMPRESSION, &compression);
  const bool has_orientation = TIFFGetField(t, TIFFTAG_ORIENTATION, &orientation) == 1;
  const bool plain_grey = ok && w > 0 && h > 0 && w <= 0x7fffffffu && h <= 0x7fffffffu && spp == 1 &&
                          (bits == 8 || bits == 16) && format == SAMPLEFORMAT_UINT &&
                          photometric == PHOTOMETRIC_MINISBLACK && !TIFFIsTiled(t) &&
                          (!has_orientation || orientation == ORIENTATION_TOPLEFT) &&
                          TIFFIsCODECConfigured(compression) &&
                          TIFFScanlineSize(t) == static_cast<tmsize_t>(w) * (bits / 8);
  if (plain_grey && flags_allow(flags, bits)) {
    cv::Mat img(static_cast<int>(h), static_cast<int>(w), bits == 16 ? CV_16UC1 : CV_8UC1);
    bool read_all = true;
    for (std::uint32_t y = 0; y < h && read_all; ++y)
      read_all = TIFFReadScanline(t, img.ptr(static_cast<int>(y)), y, 0) == 1;  // samples in host byte order
    if (read_all) {
      out = img;
      status = d::kDone;
    }
  }
  TIFFClose(t);
  return status;
}

int imread(const std::string& path, int flags, cv::Mat& out) {
  // Decided by content, not by name, as OpenCV does.
  unsigned char sig[8] = {};
  std::size_t got = 0;
  {
    d::File f(path, "rb");
    if (!f.f) return d::kNotHandled;
    got = std::fread(sig, 1, sizeof sig, f.f);
  }
  if (d::image_kind(sig, got) != d::ImageKind::kTiff) return d::kNotHandled;
  return read_tiff(path, flags, out);
}

const d::ImageIoApi kApi{d::kImageIoApiVersion, &imread, nullptr};
}  // namespace

extern "C" __attribute__((visibility("default"))) const d::ImageIoApi* shakelab_tiffio_api_v1() { return &kApi; }
