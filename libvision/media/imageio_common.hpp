#pragma once
// Helpers shared by the light image modules (png_module.cpp, tiff_module.cpp): which
// cv::imread flags a plain grey file can be read under, byte order, a FILE guard.
#include <cstdint>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>  // the cv::IMREAD_* / IMWRITE_* constants only (header, no library)
#include <string>

namespace shakelab::vision::media::detail {

// Which of cv::imread's flags a grey image of `bits` bits can be read under with
// no conversion: IMREAD_UNCHANGED, or any combination of ANYDEPTH, ANYCOLOR and
// IGNORE_ORIENTATION (IMREAD_GRAYSCALE = 0 included), where 16-bit data needs
// ANYDEPTH (without it OpenCV scales to 8 bits).
inline bool flags_allow(int flags, int bits) {
  if (flags == cv::IMREAD_UNCHANGED) return true;
  if (flags < 0 || (flags & ~(cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR | cv::IMREAD_IGNORE_ORIENTATION)) != 0) return false;
  return bits == 8 || (flags & cv::IMREAD_ANYDEPTH) != 0;
}

inline bool little_endian() {
  const std::uint16_t one = 1;
  return *reinterpret_cast<const std::uint8_t*>(&one) == 1;
}

struct File {
  std::FILE* f = nullptr;
  explicit File(const std::string& path, const char* mode) : f(std::fopen(path.c_str(), mode)) {}
  ~File() {
    if (f) std::fclose(f);
  }
  File(const File&) = delete;
  File& operator=(const File&) = delete;
};

}  // namespace shakelab::vision::media::detail
