// libFuzzer target: the frame-source openers (images, videos, HDF5 stacks) on
// arbitrary bytes. The first byte picks the file name's extension; open_movie and
// the first frames must succeed or end in shakelab::Error.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

#include "shakelab/vision/error.hpp"
#include "shakelab/vision/frame_source.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* kExt[] = {".png", ".tif", ".pgm", ".bmp", ".h5", ".mkv", ".avi", ".jpg"};
  const std::string path =
      "/tmp/shakelab_fuzz_frames_" + std::to_string(getpid()) + kExt[data[0] % (sizeof kExt / sizeof kExt[0])];
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(data + 1), static_cast<std::streamsize>(size - 1));
  }
  try {
    auto src = shakelab::vision::open_movie(path, {});
    shakelab::vision::Frame fr;
    for (int i = 0; i < 3 && src->next(fr); ++i) {
    }
  } catch (const shakelab::Error&) {
  }
  std::remove(path.c_str());
  return 0;
}
