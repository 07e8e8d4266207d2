// libshakelab_imageio.so: grey PNG reading and PNG writing on libpng alone (see
// imageio_api.hpp for the contract and why it exists; TIFF files are read by
// libshakelab_tiffio.so, so that a PNG never loads libtiff and its codecs). Every
// function mirrors what OpenCV 4.6's PNG codec (Debian 12) does for the cases it
// accepts, and declines the rest.
#include <png.h>

#include <algorithm>
#include <cctype>
#include <csetjmp>
#include <cstdio>

#include "imageio_api.hpp"
#include "imageio_common.hpp"

namespace {
namespace d = shakelab::vision::media::detail;
using d::File;
using d::flags_allow;
using d::little_endian;

// libpng reports through these: silent (a file it cannot read is declined, and OpenCV
// then reports it), and back to the setjmp point on errors.
[[noreturn]] void png_fail(png_structp png, png_const_charp) { png_longjmp(png, 1); }
void png_quiet(png_structp, png_const_charp) {}

// ---- PNG reading ----------------------------------------------------------------

// Runs inside setjmp: no objects with destructors may be created between setjmp and
// the libpng calls that can longjmp, so the pixels go into a Mat made before.
int read_png(std::FILE* f, int flags, cv::Mat& out) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, &png_fail, &png_quiet);
  if (!png) return d::kNotHandled;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    return d::kNotHandled;
  }
  cv::Mat img;
  std::vector<png_bytep> rows;
  // volatile: read after a longjmp.
  volatile int status = d::kNotHandled;
  if (setjmp(png_jmpbuf(png)) == 0) {
    png_init_io(png, f);
    png_read_info(png, info);
    png_uint_32 w = 0, h = 0;
    int bits = 0, colour = 0, interlace = 0;
    png_get_IHDR(png, info, &w, &h, &bits, &colour, &interlace, nullptr, nullptr);
    const bool plain_grey = colour == PNG_COLOR_TYPE_GRAY && (bits == 8 || bits == 16) &&
                            !png_get_valid(png, info, PNG_INFO_tRNS) && w > 0 && h > 0 &&
                            w <= 0x7fffffffu && h <= 0x7fffffffu;
#ifdef PNG_eXIf_SUPPORTED
    // OpenCV applies an EXIF orientation (unless told not to): leave such files to it.
    const bool exif = png_get_valid(png, info, PNG_INFO_eXIf) != 0;
#else
    const bool exif = false;
#endif
    if (plain_grey && !exif && flags_allow(flags, bits)) {
      if (bits == 16 && little_endian()) png_set_swap(png);
      png_set_interlace_handling(png);
      png_read_update_info(png, info);
      img.create(static_cast<int>(h), static_cast<int>(w), bits == 16 ? CV_16UC1 : CV_8UC1);
      rows.resize(h);
      for (png_uint_32 y = 0; y < h; ++y) rows[y] = img.ptr<png_byte>(static_cast<int>(y));
      png_read_image(png, rows.data());
      png_read_end(png, nullptr);
      status = d::kDone;
    }
  }
  png_destroy_read_struct(&png, &info, nullptr);
  if (status == d::kDone) out = img;
  return status;
}

bool has_extension(const std::string& path, std::initializer_list<const char*> exts) {
  const auto dot = path.rfind('.');
  if (dot == std::string::npos) return false;
  std::string e = path.substr(dot + 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  for (const char* x : exts)
    if (e == x) return true;
  return false;
}

int imread(const std::string& path, int flags, cv::Mat& out) {
  // Decided by content, not by name, as OpenCV does.
  File f(path, "rb");
  if (!f.f) return d::kNotHandled;
  unsigned char sig[8] = {};
  if (std::fread(sig, 1, sizeof sig, f.f) != sizeof sig || png_sig_cmp(sig, 0, 8) != 0) return d::kNotHandled;
  std::rewind(f.f);
  return read_png(f.f, flags, out);
}

// ---- PNG writing ----------------------------------------------------------------

// OpenCV 4.6 PngEncoder::write: without IMWRITE_PNG_COMPRESSION the SUB filter,
// zlib level 1 and the RLE strategy; with it that level and the default strategy;
// IMWRITE_PNG_STRATEGY overrides the strategy. Rows in BGR(A) order, 16-bit
// samples swapped to PNG's big-endian order.
// filter_none: PNG_FILTER_NONE whatever the level (kImwritePngFilterNone).
int write_png_file(std::FILE* f, const cv::Mat& image, int level, int strategy, bool filter_none) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, &png_fail, &png_quiet);
  if (!png) return d::kNotHandled;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return d::kNotHandled;
  }
  std::vector<png_bytep> rows(static_cast<std::size_t>(image.rows));
  for (int y = 0; y < image.rows; ++y) rows[static_cast<std::size_t>(y)] = const_cast<png_bytep>(image.ptr<png_byte>(y));
  volatile int status = d::kNotHandled;
  if (setjmp(png_jmpbuf(png)) == 0) {
    png_init_io(png, f);
    if (level >= 0) {
      png_set_compression_level(png, level);
    } else {
      png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
      png_set_compression_level(png, 1);  // Z_BEST_SPEED
    }
    if (filter_none) png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_NONE);
    png_set_compression_strategy(png, strategy);
    const int ch = image.channels();
    png_set_IHDR(png, info, static_cast<png_uint_32>(image.cols), static_cast<png_uint_32>(image.rows),
                 image.depth() == CV_8U ? 8 : 16,
                 ch == 1 ? PNG_COLOR_TYPE_GRAY : ch == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    png_set_bgr(png);
    if (little_endian()) png_set_swap(png);
    png_write_image(png, rows.data());
    png_write_end(png, info);
    status = d::kDone;
  }
  png_destroy_write_struct(&png, &info);
  return status;
}

int imwrite_png(const std::string& path, const cv::Mat& image, const std::vector<int>& params) {
  if (!has_extension(path, {"png"}) || image.empty() || image.dims != 2) return d::kNotHandled;
  if (image.depth() != CV_8U && image.depth() != CV_16U) return d::kNotHandled;
  if (image.channels() != 1 && image.channels() != 3 && image.channels() != 4) return d::kNotHandled;
  if (params.size() % 2 != 0) return d::kNotHandled;
  int level = -1, strategy = cv::IMWRITE_PNG_STRATEGY_RLE;
  bool filter_none = false;
  for (std::size_t i = 0; i < params.size(); i += 2) {
    if (params[i] == d::kPngFilterNoneParam) {
      filter_none = params[i + 1] != 0;
    } else if (params[i] == cv::IMWRITE_PNG_COMPRESSION) {
      strategy = cv::IMWRITE_PNG_STRATEGY_DEFAULT;
      level = std::clamp(params[i + 1], 0, 9);
    } else if (params[i] == cv::IMWRITE_PNG_STRATEGY) {
      strategy = std::clamp(params[i + 1], 0, static_cast<int>(cv::IMWRITE_PNG_STRATEGY_FIXED));
    } else {
      return d::kNotHandled;  // bilevel, or a parameter of another format
    }
  }
  int status = d::kNotHandled;
  {
    File f(path, "wb");
    if (!f.f) return d::kNotHandled;  // OpenCV then fails the same way and reports it
    status = write_png_file(f.f, image, level, strategy, filter_none);
    if (status == d::kDone && (std::fflush(f.f) != 0 || std::ferror(f.f))) status = d::kNotHandled;
  }
  if (status != d::kDone) std::remove(path.c_str());
  return status;
}

const d::ImageIoApi kApi{d::kImageIoApiVersion, &imread, &imwrite_png};
}  // namespace

extern "C" __attribute__((visibility("default"))) const d::ImageIoApi* shakelab_imageio_api_v1() { return &kApi; }
