#pragma once
// Image and video file codecs, loaded on first use.
//
// OpenCV's imgcodecs and videoio (Debian's builds) pull in about 190 shared
// libraries (GDAL, GStreamer, FFmpeg, ...): loading them at process start cost
// 0.3-1.5 s for every `shakelab` command, even `--help` (issue 14). They are linked
// only into a separate module, libshakelab_media.so, which this interface loads
// with dlopen the first time an image or video file is read or written. HDF5
// stacks, simulations and the analyses never load it.
//
// Grey PNG and TIFF files (8/16-bit, the frames of PIV and of image sequences)
// are read, and PNG files written, by two light modules whenever the result is the
// same as OpenCV's: libshakelab_imageio.so (PNG, on libpng alone) and
// libshakelab_tiffio.so (TIFF, on libtiff alone, whose codecs bring another ~10
// libraries), each loaded the first time a file of its kind (by its first bytes)
// is read; anything else (colour read as grey, palettes, transparency, EXIF
// orientation, other formats) goes to the codec module. They are looked for as the
// codec module is ($SHAKELAB_IMAGEIO_MODULE / $SHAKELAB_TIFFIO_MODULE first);
// SHAKELAB_NO_IMAGEIO=1 sends everything to the codec module.
//
// The module is looked for in this order: $SHAKELAB_MEDIA_MODULE (a path to the
// .so), beside the running executable, ../lib/shakelab/ beside the executable, and
// the build tree it was built in. If none loads, the first call throws Error naming
// the paths tried and dlopen's message.
//
// The wrappers mirror the subset of cv::imread / cv::imwrite / cv::VideoCapture /
// cv::VideoWriter the library uses, with the same meaning (cv::IMREAD_* flags,
// cv::CAP_PROP_* properties, API preference cv::CAP_*). Thread-safety: loading is
// thread-safe (std::call_once); each VideoCapture / VideoWriter object is used by
// one thread at a time, as OpenCV's.
#include <opencv2/core.hpp>

#include <memory>
#include <string>
#include <vector>

namespace shakelab::vision::media {

// The interface the module implements (one vtable per object; same compiler and
// standard library on both sides of the dlopen boundary).
class VideoCaptureImpl {
 public:
  virtual ~VideoCaptureImpl() = default;
  virtual bool open(const std::string& path, int api) = 0;
  virtual bool is_opened() const = 0;
  virtual double get(int prop) const = 0;
  virtual bool grab() = 0;
  virtual bool read(cv::Mat& out) = 0;
  virtual void release() = 0;
};
class VideoWriterImpl {
 public:
  virtual ~VideoWriterImpl() = default;
  virtual bool open(const std::string& path, int api, int fourcc, double fps, cv::Size size, bool color) = 0;
  virtual bool is_opened() const = 0;
  virtual void write(const cv::Mat& frame) = 0;
  virtual void release() = 0;
};

// What the module exports (extern "C" shakelab_media_api_v1 returns it).
struct Api {
  int version;  // kApiVersion
  cv::Mat (*imread)(const std::string& path, int flags);
  bool (*imwrite)(const std::string& path, const cv::Mat& image, const std::vector<int>& params);
  VideoCaptureImpl* (*new_capture)();
  VideoWriterImpl* (*new_writer)();
};
inline constexpr int kApiVersion = 1;

// Loads the module if needed (throws Error if it cannot).
const Api& api();
// Whether the module has been loaded in this process (for tests of laziness).
bool loaded();
// Whether the light PNG / TIFF module is in use (found, and not disabled); loads it.
bool imageio_available();
bool tiffio_available();
// Loads now the light module that would read `path` (by its first bytes; nothing
// for other or unreadable files), so that a later imread finds it loaded: the
// start-up prefetch of tools/app.cpp calls it on a background thread. Never
// throws; thread-safe (the same std::call_once as imread).
void preload_reader_for(const std::string& path);

// As cv::imread / cv::imwrite: an empty Mat / false when the file cannot be read /
// written (the module itself missing throws Error).
cv::Mat imread(const std::string& path, int flags);
bool imwrite(const std::string& path, const cv::Mat& image, const std::vector<int>& params = {});
// shakelab's own imwrite parameter (OpenCV 4.6 has none for it and ignores unknown
// ones): {kImwritePngFilterNone, 1} writes PNG rows unfiltered (libpng's
// PNG_FILTER_NONE) instead of OpenCV's SUB filter (no level given) or libpng's
// adaptive choice among all five filters (a level given). Same pixels; the cheapest
// encoding of flat-colour pictures (see tools/support/src/plot.cpp, write_png).
inline constexpr int kImwritePngFilterNone = 0x53480001;

class VideoCapture {
 public:
  VideoCapture() = default;
  bool open(const std::string& path, int api);
  bool isOpened() const { return impl_ && impl_->is_opened(); }
  double get(int prop) const { return impl_ ? impl_->get(prop) : 0.0; }
  bool grab() { return impl_ && impl_->grab(); }
  bool read(cv::Mat& out) { return impl_ && impl_->read(out); }
  void release() {
    if (impl_) impl_->release();
  }

 private:
  std::unique_ptr<VideoCaptureImpl> impl_;
};

class VideoWriter {
 public:
  VideoWriter() = default;
  static int fourcc(char c1, char c2, char c3, char c4) {
    return (c1 & 255) + ((c2 & 255) << 8) + ((c3 & 255) << 16) + ((c4 & 255) << 24);
  }
  bool open(const std::string& path, int api, int fourcc, double fps, cv::Size size, bool color = true);
  bool isOpened() const { return impl_ && impl_->is_opened(); }
  void write(const cv::Mat& frame) {
    if (impl_) impl_->write(frame);
  }
  void release() {
    if (impl_) impl_->release();
  }

 private:
  std::unique_ptr<VideoWriterImpl> impl_;
};

}  // namespace shakelab::vision::media
