#include "shakelab/vision/frame_sink.hpp"

#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>  // flags only: the codecs load lazily (media.hpp)
#include <opencv2/videoio.hpp>  // constants only

#include "shakelab/vision/error.hpp"
#include "shakelab/vision/media.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/core/pattern.hpp"
#include "shakelab/core/fs_error.hpp"

namespace fs = std::filesystem;

namespace shakelab::vision {
namespace {

std::string lower_ext(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (auto& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

class VideoSink : public FrameSink {
 public:
  VideoSink(const std::string& path, int w, int h, double fps) : out_(path), w_(w), h_(h) {
    const int fourcc = media::VideoWriter::fourcc('F', 'F', 'V', '1');
    // A video container must store a rate; inventing one (25 frames/s) would make
    // every later analysis of the output trust a rate the input never had (issue 13).
    if (!(fps > 0))
      throw Error("'" + path + "': the input stores no frame rate and a video file must have one: give --fps, or "
                  "write an HDF5 stack (.h5) or PNG frames, which keep the rate unknown");
    const double rate = fps;
    writer_.open(out_.temp_path().string(), cv::CAP_FFMPEG, fourcc, rate, cv::Size(w, h), false);
    if (!writer_.isOpened())
      throw Error("cannot create video '" + path + "' (FFV1 in " + lower_ext(path) +
                  " via FFmpeg)");
  }
  void write(ImageView<std::uint8_t> f) override {
    SHAKELAB_ASSERT(f.width() == w_ && f.height() == h_);
    cv::Mat m(h_, w_, CV_8U, const_cast<std::uint8_t*>(f.data()), static_cast<std::size_t>(f.stride()));
    writer_.write(m);
    ++n_;
  }
  std::int64_t written() const override { return n_; }
  void commit() override {
    writer_.release();
    verify_written();
    out_.commit();
  }
  void keep_partial() override {
    writer_.release();
    out_.keep_partial();
  }

 private:
  // OpenCV's VideoWriter reports no write errors (a full disk loses frames
  // silently), so the closed file is read back: its frame count must be what was
  // written (issue 15).
  void verify_written() {
    std::int64_t stored = -1;
    try {
      media::VideoCapture cap;
      if (cap.open(out_.temp_path().string(), cv::CAP_FFMPEG)) {
        stored = 0;
        cv::Mat m;
        while (cap.read(m)) ++stored;
      }
    } catch (const cv::Exception&) {
      stored = -1;
    }
    if (stored != n_)
      throw Error("video '" + out_.final_path().string() + "': wrote " + std::to_string(n_) + " frames but the file " +
                  (stored < 0 ? std::string("cannot be read back") : "holds " + std::to_string(stored)) +
                  core::space_note(out_.temp_path()) + "; output not committed");
  }
  OutputFile out_;
  media::VideoWriter writer_;  // codecs loaded on first use
  int w_, h_;
  std::int64_t n_ = 0;
};

class Hdf5Sink : public FrameSink {
 public:
  Hdf5Sink(const std::string& path, int w, int h, double fps, const Provenance& prov, const Attrs& extra)
      : out_(path), writer_(out_.temp_path().string()) {
    writer_.write_provenance(prov);
    Attrs attrs{{"units", std::string("grey level")},
                {"axes", std::string("frame, row (down), column (right)")},
                {"fps", fps},
                {"bit_depth", std::int64_t{8}}};
    attrs.insert(attrs.end(), extra.begin(), extra.end());
    appender_ = std::make_unique<H5Appender<std::uint8_t>>(
        writer_, "/frames", std::vector<hsize_t>{static_cast<hsize_t>(h), static_cast<hsize_t>(w)}, attrs, 1);
  }
  void write(ImageView<std::uint8_t> f) override {
    if (f.stride() == f.width()) {
      appender_->append(f.data());
    } else {
      const auto img = copy_image(f);
      appender_->append(img.data());
    }
    writer_.flush_if_due();
  }
  std::int64_t written() const override { return static_cast<std::int64_t>(appender_->size()); }
  void commit() override {
    appender_->close();
    appender_.reset();
    writer_.close();
    out_.commit();
  }
  void keep_partial() override {
    appender_->close();
    appender_.reset();
    writer_.close();
    out_.keep_partial();
  }

 private:
  OutputFile out_;
  H5Writer writer_;
  std::unique_ptr<H5Appender<std::uint8_t>> appender_;
};

// PNG sequence: frames are written to "<dir>/.shakelab.partial.<pattern>/" and moved
// into "<dir>" on commit. The pattern is an IndexPattern (never a printf format),
// the output is locked against a second run, and a partial directory of an earlier
// run is moved aside, not deleted.
class PngSink : public FrameSink {
 public:
  explicit PngSink(const std::string& pattern)
      : dir_(pattern_dir(pattern)), name_(pattern_name(pattern)), index_(name_, "output pattern") {
    std::error_code mk;
    fs::create_directories(dir_, mk);
    core::require_writable_directory(dir_, "output", pattern);
    lock_ = std::make_unique<core::OutputLock>(dir_ / index_.without_field());
    tmp_ = dir_ / (".shakelab.partial." + index_.without_field());
    if (fs::exists(fs::symlink_status(tmp_))) core::set_aside(tmp_);
    std::error_code ec;
    fs::create_directories(tmp_, ec);  // the pattern's directory too, as before
    if (ec) throw Error("output '" + pattern + "': cannot create '" + tmp_.string() + "': " + ec.message());
  }
  ~PngSink() override {
    if (!done_) {
      std::error_code ec;
      fs::remove_all(tmp_, ec);
    }
  }
  void write(ImageView<std::uint8_t> f) override {
    const std::string name = index_.format(n_);
    cv::Mat m(f.height(), f.width(), CV_8U, const_cast<std::uint8_t*>(f.data()), static_cast<std::size_t>(f.stride()));
    bool ok = false;
    try {
      ok = media::imwrite((tmp_ / name).string(), m);
    } catch (const cv::Exception& e) {
      throw Error("cannot write PNG '" + (tmp_ / name).string() + "': " + e.what());
    }
    if (!ok) throw Error("cannot write PNG '" + (tmp_ / name).string() + "'" + core::space_note(tmp_));
    ++n_;
  }
  std::int64_t written() const override { return n_; }
  void commit() override {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(tmp_)) {
      fs::rename(e.path(), dir_ / e.path().filename(), ec);
      if (ec) throw Error("cannot move '" + e.path().string() + "' into '" + dir_.string() + "': " + ec.message());
    }
    fs::remove_all(tmp_, ec);
    done_ = true;
    lock_->release();
  }
  void keep_partial() override { done_ = true; }

 private:
  static fs::path pattern_dir(const std::string& pattern) {
    const fs::path p(pattern.empty() || pattern.back() == '/' ? pattern + "frame_%06d.png" : pattern);
    return p.has_parent_path() ? p.parent_path() : fs::path(".");
  }
  static std::string pattern_name(const std::string& pattern) {
    const fs::path p(pattern.empty() || pattern.back() == '/' ? pattern + "frame_%06d.png" : pattern);
    const std::string name = p.filename().string();
    if (name.find('%') == std::string::npos)
      throw Error("output '" + pattern + "': a PNG sequence needs a numbered pattern such as "
                  "frames/frame_%05d.png, or a directory name ending in '/'");
    return name;
  }
  fs::path dir_;
  std::string name_;
  core::IndexPattern index_;
  std::unique_ptr<core::OutputLock> lock_;
  fs::path tmp_;
  std::int64_t n_ = 0;
  bool done_ = false;
};

}  // namespace

std::unique_ptr<FrameSink> open_frame_sink(const std::string& path, int width, int height,
                                           double fps, const Provenance& provenance,
                                           const Attrs& frames_attrs) {
  const std::string ext = lower_ext(path);
  if (ext == ".mkv" || ext == ".avi") return std::make_unique<VideoSink>(path, width, height, fps);
  if (ext == ".h5" || ext == ".hdf5") return std::make_unique<Hdf5Sink>(path, width, height, fps, provenance, frames_attrs);
  if (ext == ".png" || (!path.empty() && path.back() == '/')) return std::make_unique<PngSink>(path);
  throw Error("output '" + path + "': unknown format; expected .mkv or .avi (FFV1 video), "
              ".h5 (HDF5 stack) or a PNG pattern like frames/f_%05d.png");
}

}  // namespace shakelab::vision
