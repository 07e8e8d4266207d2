#pragma once
// Writing 8-bit frame sequences, the format chosen by the output name:
//   *.mkv, *.avi  lossless FFV1 video (gray)
//   *.h5          HDF5 stack /frames [frames, height, width] uint8
//   *%d*.png      PNG sequence (printf pattern), or a directory name ending in '/'
// Everything is written under a .partial name and renamed by commit().
#include <cstdint>
#include <memory>
#include <string>

#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/image.hpp"

namespace shakelab::vision {

class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void write(ImageView<std::uint8_t> frame) = 0;
  virtual std::int64_t written() const = 0;
  // Finish and move into place.
  virtual void commit() = 0;
  // Keep the .partial output (interrupted run) instead of deleting it.
  virtual void keep_partial() = 0;
};

// Throws shakelab::Error naming the path if the format is unknown or the file
// cannot be created. fps is stored as the file's rate. `provenance` is written
// into HDF5 outputs, and `frames_attrs` onto their /frames (e.g. cell_depth_d for a
// rendered simulation; other formats have no place for them).
std::unique_ptr<FrameSink> open_frame_sink(const std::string& path, int width, int height,
                                           double fps, const Provenance& provenance = {},
                                           const Attrs& frames_attrs = {});

}  // namespace shakelab::vision
