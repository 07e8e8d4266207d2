#include "shakelab/vision/frame_source.hpp"

#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/core/hdf5_chunks.hpp"
#include "shakelab/core/hdf5_probe.hpp"
#include "shakelab/core/pattern.hpp"
#include "shakelab/vision/media.hpp"

#include "shakelab/core/hdf5_api.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>  // flags only: the codecs load lazily (media.hpp)
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>  // constants only
#include <thread>

namespace fs = std::filesystem;

namespace shakelab::vision {

void SourceOptions::validate(const MovieInfo& info) const {
  if (fps < 0) throw Error("SourceOptions::fps = " + std::to_string(fps) + ": the recording rate must be > 0");
  if (roi && !roi->inside(info.width, info.height))
    throw Error("SourceOptions::roi = " + std::to_string(roi->x) + "," + std::to_string(roi->y) + "," +
                std::to_string(roi->width) + "," + std::to_string(roi->height) +
                ": outside the " + std::to_string(info.width) + "x" + std::to_string(info.height) +
                " frames of '" + info.path + "'");
  if (range.first >= info.frame_count)
    throw Error("SourceOptions::range: first frame " + std::to_string(range.first) + " is past the end of '" +
                info.path + "' (" + std::to_string(info.frame_count) + " frames)");
}

bool is_hdf5_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char sig[8] = {};
  if (!in.read(sig, 8)) return false;
  static const char kSig[8] = {'\x89', 'H', 'D', 'F', '\r', '\n', '\x1a', '\n'};
  return std::equal(sig, sig + 8, kSig);
}

namespace {

// Convert a decoded OpenCV image (any channel count, 8 or 16 bit) to a gray frame.
void mat_to_frame(const cv::Mat& mat, const std::optional<Rect>& roi, Frame& out, Channel channel = Channel::kLuma) {
  cv::Mat gray;
  if (mat.channels() >= 3 && channel != Channel::kLuma) {
    // OpenCV stores colour as B, G, R(, A).
    cv::extractChannel(mat, gray, channel == Channel::kBlue ? 0 : channel == Channel::kGreen ? 1 : 2);
  } else if (mat.channels() == 3) {
    cv::cvtColor(mat, gray, cv::COLOR_BGR2GRAY);
  } else if (mat.channels() == 4) {
    cv::cvtColor(mat, gray, cv::COLOR_BGRA2GRAY);
  } else {
    gray = mat;
  }
  if (roi) gray = gray(cv::Rect(roi->x, roi->y, roi->width, roi->height));
  out.pixels.resize(gray.cols, gray.rows);
  if (gray.depth() == CV_8U) {
    for (int y = 0; y < gray.rows; ++y) {
      const auto* src = gray.ptr<std::uint8_t>(y);
      std::copy(src, src + gray.cols, out.pixels.row(y));
    }
  } else if (gray.depth() == CV_16U) {
    for (int y = 0; y < gray.rows; ++y) {
      const auto* src = gray.ptr<std::uint16_t>(y);
      std::copy(src, src + gray.cols, out.pixels.row(y));
    }
  } else {
    throw Error("unsupported pixel type (expected 8- or 16-bit unsigned)");
  }
}

}  // namespace

Channel parse_channel(const std::string& text, const std::string& option) {
  if (text == "luma") return Channel::kLuma;
  if (text == "r") return Channel::kRed;
  if (text == "g") return Channel::kGreen;
  if (text == "b") return Channel::kBlue;
  throw Error(option + " '" + text + "': expected luma, r, g or b");
}

namespace {

int depth_bits(int cv_depth) { return cv_depth == CV_16U ? 16 : 8; }

// Shared bookkeeping of range selection for random-access sources.
class IndexedSource : public FrameSource {
 public:
  IndexedSource(MovieInfo info, const SourceOptions& opt) : info_(std::move(info)), opt_(opt) {
    opt_.validate(info_);
    const std::int64_t stop =
        opt_.range.last < 0 ? info_.frame_count : std::min(opt_.range.last, info_.frame_count);
    next_ = opt_.range.first;
    stop_ = stop;
    selected_ = stop > next_ ? (stop - next_ + opt_.range.step - 1) / opt_.range.step : 0;
    fps_ = opt_.fps > 0 ? opt_.fps : info_.stored_fps;
  }
  const MovieInfo& info() const override { return info_; }
  std::int64_t selected_count() const override { return selected_; }
  double fps() const override { return fps_; }
  int width() const override { return opt_.roi ? opt_.roi->width : info_.width; }
  int height() const override { return opt_.roi ? opt_.roi->height : info_.height; }
  bool next(Frame& out) override {
    if (next_ >= stop_) return false;
    read_frame(next_, out);
    out.index = next_;
    out.time_s = fps_ > 0 ? static_cast<double>(next_) / fps_ : 0.0;
    out.bit_depth = info_.bit_depth;
    next_ += opt_.range.step;
    return true;
  }

 protected:
  virtual void read_frame(std::int64_t index, Frame& out) = 0;
  MovieInfo info_;
  SourceOptions opt_;

 private:
  std::int64_t next_ = 0, stop_ = 0, selected_ = 0;
  double fps_ = 0;
};

// ---------------------------------------------------------------- video files
class VideoSource : public FrameSource {
 public:
  VideoSource(const std::string& path, const SourceOptions& opt) : opt_(opt) {
    if (!cap_.open(path, cv::CAP_FFMPEG))
      throw Error("cannot open '" + path +
                  "' as a video (expected a readable AVI/MP4/MKV/MOV file)");
    info_.path = path;
    info_.kind = "video";
    const int fourcc = static_cast<int>(cap_.get(cv::CAP_PROP_FOURCC));
    for (int i = 0; i < 4; ++i) {
      const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
      if (c >= 32 && c < 127) info_.codec.push_back(c);
    }
    info_.width = static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_WIDTH));
    info_.height = static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_HEIGHT));
    info_.stored_fps = cap_.get(cv::CAP_PROP_FPS);
    info_.frame_count = static_cast<std::int64_t>(cap_.get(cv::CAP_PROP_FRAME_COUNT));
    info_.bit_depth = 8;  // OpenCV's FFmpeg backend delivers 8-bit frames
    if (info_.width <= 0 || info_.height <= 0 || info_.frame_count <= 0) {
      // Some containers carry no count: read once to learn it.
      std::int64_t n = 0;
      cv::Mat m;
      while (cap_.read(m)) {
        if (n == 0) {
          info_.width = m.cols;
          info_.height = m.rows;
        }
        ++n;
      }
      info_.frame_count = n;
      cap_.release();
      cap_.open(path, cv::CAP_FFMPEG);
    }
    if (info_.frame_count <= 0) throw Error("'" + path + "' contains no readable frames");
    opt_.validate(info_);
    stop_ = opt_.range.last < 0 ? info_.frame_count : std::min(opt_.range.last, info_.frame_count);
    selected_ = stop_ > opt_.range.first
                    ? (stop_ - opt_.range.first + opt_.range.step - 1) / opt_.range.step
                    : 0;
    fps_ = opt_.fps > 0 ? opt_.fps : info_.stored_fps;
  }
  const MovieInfo& info() const override { return info_; }
  std::int64_t selected_count() const override { return selected_; }
  std::int64_t frames_lost() const override { return lost_; }
  double fps() const override { return fps_; }
  int width() const override { return opt_.roi ? opt_.roi->width : info_.width; }
  int height() const override { return opt_.roi ? opt_.roi->height : info_.height; }

  bool next(Frame& out) override {
    if (ended_) return false;
    const std::int64_t want =
        delivered_ == 0 ? opt_.range.first : last_index_ + opt_.range.step;
    if (want >= stop_) {
      ended_ = true;
      return false;
    }
    // Skip by grabbing: exact for every codec, unlike seeking.
    while (position_ < want) {
      if (!cap_.grab()) return truncated(want);
      ++position_;
    }
    if (!cap_.read(mat_)) return truncated(want);
    ++position_;
    if (mat_.cols != info_.width || mat_.rows != info_.height)
      throw Error("'" + info_.path + "': frame " + std::to_string(want) + " is " +
                  std::to_string(mat_.cols) + "x" + std::to_string(mat_.rows) + ", expected " +
                  std::to_string(info_.width) + "x" + std::to_string(info_.height));
    mat_to_frame(mat_, opt_.roi, out, opt_.channel);
    out.index = want;
    out.time_s = fps_ > 0 ? static_cast<double>(want) / fps_ : 0.0;
    out.bit_depth = 8;
    last_index_ = want;
    ++delivered_;
    return true;
  }

 private:
  bool truncated(std::int64_t want) {
    ended_ = true;
    lost_ = selected_ - delivered_;
    // Containers whose count is estimated from the duration may promise one frame
    // too many; that is not truncation.
    if (want >= info_.frame_count - 1 && lost_ <= 1) {
      lost_ = 0;
      selected_ = delivered_;
      return false;
    }
    const std::string msg = "'" + info_.path + "' is truncated: frame " + std::to_string(want) +
                            " of " + std::to_string(info_.frame_count) +
                            " could not be decoded (" + std::to_string(lost_) +
                            " selected frames lost)";
    if (!opt_.allow_truncated) throw Error(msg + "; set SourceOptions::allow_truncated to keep the frames read");
    std::fprintf(stderr, "shakelab: warning: %s\n", msg.c_str());
    return false;
  }
  media::VideoCapture cap_;  // codecs loaded on first use
  cv::Mat mat_;
  MovieInfo info_;
  SourceOptions opt_;
  std::int64_t stop_ = 0, selected_ = 0, delivered_ = 0, last_index_ = -1, position_ = 0,
               lost_ = 0;
  double fps_ = 0;
  bool ended_ = false;
};

// ------------------------------------------------------------ image sequences
bool has_image_extension(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".tif" || ext == ".tiff" || ext == ".png" || ext == ".bmp" || ext == ".pgm" ||
         ext == ".jpg" || ext == ".jpeg";
}

// Sort names so that img2 comes before img10 (numbers compared by value).
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) && std::isdigit(static_cast<unsigned char>(b[j]))) {
      std::size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2]))) ++i2;
      while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2]))) ++j2;
      const auto na = std::stoull(a.substr(i, i2 - i)), nb = std::stoull(b.substr(j, j2 - j));
      if (na != nb) return na < nb;
      i = i2;
      j = j2;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

std::vector<std::string> list_sequence(const std::string& path, std::string* gap_note = nullptr) {
  std::vector<std::string> files;
  if (fs::is_directory(path)) {
    for (const auto& e : fs::directory_iterator(path))
      if (e.is_regular_file() && has_image_extension(e.path())) files.push_back(e.path().string());
    std::sort(files.begin(), files.end(), natural_less);
    if (files.empty())
      throw Error("directory '" + path + "' holds no TIFF/PNG/BMP/PGM/JPEG images");
    return files;
  }
  // Numbered pattern (never used as a printf format): find the first index that
  // exists (0..9999), then run on until the first missing number.
  const core::IndexPattern pattern(path, "input pattern");
  std::int64_t start = -1;
  for (std::int64_t i = 0; i < 10000 && start < 0; ++i)
    if (fs::exists(pattern.format(i))) start = i;
  if (start < 0) throw Error("no file matches the image pattern '" + path + "' (numbers 0..9999 tried)");
  std::int64_t i = start;
  for (;; ++i) {
    std::string name = pattern.format(i);
    if (!fs::exists(name)) break;
    files.push_back(std::move(name));
  }
  // A numbering gap ends the sequence; say so when later numbers exist, so that a
  // missing file does not silently shorten the movie.
  if (gap_note != nullptr)
    for (std::int64_t k = i + 1; k < i + 1000; ++k)
      if (fs::exists(pattern.format(k))) {
        *gap_note = "image sequence '" + path + "' stops at a numbering gap: '" + pattern.format(i) +
                    "' is missing but '" + pattern.format(k) + "' exists; read " + std::to_string(files.size()) +
                    " files (" + std::to_string(start) + ".." + std::to_string(i - 1) + ")";
        break;
      }
  return files;
}

cv::Mat read_image(const std::string& file) {
  if (!fs::exists(file)) throw Error("image '" + file + "' does not exist");
  cv::Mat m = media::imread(file, cv::IMREAD_UNCHANGED);
  if (m.empty()) throw Error("cannot read image '" + file + "' (unreadable or not an image)");
  if (m.depth() != CV_8U && m.depth() != CV_16U)
    throw Error("image '" + file + "' is not 8- or 16-bit unsigned");
  return m;
}

class SequenceSource : public IndexedSource {
 public:
  SequenceSource(MovieInfo info, std::vector<std::string> files, int depth,
                 const SourceOptions& opt)
      : IndexedSource(std::move(info), opt), files_(std::move(files)), depth_(depth) {}

  static std::unique_ptr<FrameSource> open(const std::string& path, const SourceOptions& opt) {
    std::string gap;
    auto files = list_sequence(path, &gap);
    const cv::Mat first = read_image(files.front());
    MovieInfo info;
    info.path = path;
    info.kind = "image-sequence";
    info.codec = fs::path(files.front()).extension().string().substr(1);
    info.frame_count = static_cast<std::int64_t>(files.size());
    info.width = first.cols;
    info.height = first.rows;
    info.bit_depth = depth_bits(first.depth());
    info.warning = gap;
    return std::make_unique<SequenceSource>(info, std::move(files), first.depth(), opt);
  }

 protected:
  void read_frame(std::int64_t index, Frame& out) override {
    const auto& file = files_[static_cast<std::size_t>(index)];
    const cv::Mat m = read_image(file);
    if (m.cols != info_.width || m.rows != info_.height)
      throw Error("image '" + file + "' is " + std::to_string(m.cols) + "x" +
                  std::to_string(m.rows) + ", but the sequence started with " +
                  std::to_string(info_.width) + "x" + std::to_string(info_.height) + " ('" +
                  files_.front() + "')");
    if (m.depth() != depth_)
      throw Error("image '" + file + "' is " + std::to_string(depth_bits(m.depth())) +
                  "-bit, but the sequence started with " + std::to_string(depth_bits(depth_)) +
                  "-bit images ('" + files_.front() + "')");
    mat_to_frame(m, opt_.roi, out, opt_.channel);
  }

 private:
  std::vector<std::string> files_;
  int depth_;
};

// ---------------------------------------------------------------- HDF5 stacks
std::string find_stack(hid_t file, const std::string& path) {
  for (const char* name : {"/frames", "/movie", "/images"})
    if (hdf5_path_exists(file, name)) return name;
  // Otherwise the first 3-D dataset at the root (looked through by index, as the
  // damaged-file probe walks the root group).
  const core::Hdf5Api& h = core::hdf5_api();
  const core::H5Id root(core::h5_check(h.H5Oopen(file, "/", H5P_DEFAULT), "H5Oopen"));
  H5G_info_t g{};
  core::h5_check(h.H5Gget_info(root.get(), &g), "H5Gget_info");
  for (hsize_t i = 0; i < g.nlinks; ++i) {
    H5O_info_t info{};
    core::h5_check(h.H5Oget_info_by_idx2(root.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, &info, H5O_INFO_BASIC,
                                         H5P_DEFAULT),
                   "H5Oget_info_by_idx2");
    if (info.type != H5O_TYPE_DATASET) continue;
    const ssize_t len = core::h5_check(
        h.H5Lget_name_by_idx(root.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT),
        "H5Lget_name_by_idx");
    std::string name(static_cast<std::size_t>(len) + 1, '\0');
    core::h5_check(h.H5Lget_name_by_idx(root.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(), name.size(),
                                        H5P_DEFAULT),
                   "H5Lget_name_by_idx");
    name.resize(static_cast<std::size_t>(len));
    const core::H5Id ds(core::h5_check(h.H5Dopen2(root.get(), name.c_str(), H5P_DEFAULT), "H5Dopen2"));
    const core::H5Id space(core::h5_check(h.H5Dget_space(ds.get()), "H5Dget_space"));
    if (h.H5Sget_simple_extent_ndims(space.get()) == 3) return "/" + name;
  }
  throw Error("HDF5 file '" + path + "' holds no frame stack (expected a 3-D dataset "
              "[frames, height, width] named /frames, or name it as FILE.h5:/DATASET)");
}

class Hdf5Source : public IndexedSource {
 public:
  Hdf5Source(MovieInfo info, core::H5Id file, core::H5Id ds, const SourceOptions& opt)
      : IndexedSource(std::move(info), opt), file_(std::move(file)), ds_(std::move(ds)) {
    // One chunk per frame in the machine's byte order (what shakelab writes): the
    // chunk check's inflated bytes are the frame, so it is decoded once, not twice.
    const core::Hdf5Api& h = core::hdf5_api();
    const core::H5Id type(core::h5_check(h.H5Dget_type(ds_.get()), "H5Dget_type"));
    const std::size_t size = h.H5Tget_size(type.get());
    const bool native = size == 1 || h.H5Tget_order(type.get()) == h.H5Tget_order(h.H5T_NATIVE_UINT16_g);
    const auto& c = chunks_.chunk_dims();
    direct_ = chunks_.active() && native && chunks_.element_bytes() == size && c.size() == 3 && c[0] == 1 &&
              c[1] == static_cast<hsize_t>(info_.height) && c[2] == static_cast<hsize_t>(info_.width);
  }

  static std::unique_ptr<FrameSource> open(const std::string& path, const std::string& dataset,
                                           const SourceOptions& opt) {
    core::hdf5_quiet();
    const core::Hdf5Api& h = core::hdf5_api();
    using core::h5_check;
    try {
      core::H5Id file = core::hdf5_open_read(path);  // damaged headers refused first (hdf5_probe.hpp)
      const std::string name = dataset.empty() ? find_stack(file.get(), path) : dataset;
      if (!hdf5_path_exists(file.get(), name))
        throw Error("HDF5 file '" + path + "' has no dataset '" + name + "'");
      core::H5Id ds(h5_check(h.H5Dopen2(file.get(), name.c_str(), H5P_DEFAULT), "H5Dopen2"));
      const core::H5Id space(h5_check(h.H5Dget_space(ds.get()), "H5Dget_space"));
      if (h.H5Sget_simple_extent_ndims(space.get()) != 3)
        throw Error("dataset '" + name + "' in '" + path +
                    "' is not 3-D (expected [frames, height, width])");
      hsize_t dims[3];
      h5_check(h.H5Sget_simple_extent_dims(space.get(), dims, nullptr), "H5Sget_simple_extent_dims");
      // A damaged file can declare any shape (found by fuzz_frames: a side that
      // overflows int); no camera frame is larger than this.
      constexpr hsize_t kMaxSidePx = 1 << 16;
      if (dims[1] < 1 || dims[2] < 1 || dims[1] > kMaxSidePx || dims[2] > kMaxSidePx)
        throw Error("dataset '" + name + "' in '" + path + "' declares frames of " + std::to_string(dims[2]) + " x " +
                    std::to_string(dims[1]) + " px (expected 1 to " + std::to_string(kMaxSidePx) +
                    " px per side): damaged, or not an image stack");
      const core::H5Id type(h5_check(h.H5Dget_type(ds.get()), "H5Dget_type"));
      int bits = 0;
      if (h.H5Tget_class(type.get()) == H5T_INTEGER) {
        const H5T_sign_t sign = h.H5Tget_sign(type.get());
        const std::size_t size = h.H5Tget_size(type.get());
        if (sign == H5T_SGN_NONE && size == 1) bits = 8;
        if (sign == H5T_SGN_NONE && size == 2) bits = 16;
      }
      if (bits == 0)
        throw Error("dataset '" + name + "' in '" + path + "' is not uint8 or uint16");
      MovieInfo info;
      info.path = path;
      info.kind = "hdf5";
      info.codec = bits == 8 ? "uint8" : "uint16";
      info.frame_count = static_cast<std::int64_t>(dims[0]);
      info.height = static_cast<int>(dims[1]);
      info.width = static_cast<int>(dims[2]);
      info.bit_depth = bits;
      // Optional scalar attributes: one value is read only from an attribute that holds
      // one (an attribute of 1000 values read into one int would overrun it).
      const auto scalar = [&h](hid_t obj, const char* attr) {
        if (h5_check(h.H5Aexists(obj, attr), "H5Aexists") <= 0) return false;
        const core::H5Id a(h5_check(h.H5Aopen(obj, attr, H5P_DEFAULT), "H5Aopen"));
        const core::H5Id t(h5_check(h.H5Aget_type(a.get()), "H5Aget_type"));
        const core::H5Id s(h5_check(h.H5Aget_space(a.get()), "H5Aget_space"));
        const H5T_class_t c = h.H5Tget_class(t.get());
        return h5_check(h.H5Sget_simple_extent_npoints(s.get()), "H5Sget_simple_extent_npoints") == 1 &&
               (c == H5T_INTEGER || c == H5T_FLOAT);
      };
      const auto read_scalar = [&h](hid_t obj, const char* attr, hid_t mem_type, void* out) {
        const core::H5Id a(h5_check(h.H5Aopen(obj, attr, H5P_DEFAULT), "H5Aopen"));
        h5_check(h.H5Aread(a.get(), mem_type, out), "H5Aread");
      };
      if (scalar(ds.get(), "bit_depth")) {
        int b = 0;
        read_scalar(ds.get(), "bit_depth", h.H5T_NATIVE_INT_g, &b);
        if (b > 0 && b <= bits) info.bit_depth = b;
      }
      for (const hid_t obj : {ds.get(), file.get()})  // (the file's: its root group's)
        if (info.stored_fps == 0 && scalar(obj, "fps")) {
          read_scalar(obj, "fps", h.H5T_NATIVE_DOUBLE_g, &info.stored_fps);
          if (!std::isfinite(info.stored_fps) || info.stored_fps < 0) info.stored_fps = 0;  // unknown, as when absent
        }
      if (info.frame_count == 0) throw Error("HDF5 stack '" + path + "' contains no frames");
      return std::make_unique<Hdf5Source>(info, std::move(file), std::move(ds), opt);
    } catch (const core::Hdf5Exception& e) {
      throw Error("cannot read HDF5 file '" + path + "': " + e.what());
    }
  }

 protected:
  void read_frame(std::int64_t index, Frame& out) override {
    const hsize_t h = static_cast<hsize_t>(info_.height), w = static_cast<hsize_t>(info_.width);
    const hsize_t offset[3] = {static_cast<hsize_t>(index), 0, 0};
    const hsize_t count[3] = {1, h, w};
    // Frames may be read on a prefetch thread: libhdf5's error printing is per thread.
    core::hdf5_quiet();
    const core::Hdf5Api& h5 = core::hdf5_api();
    using core::h5_check;
    try {
      full_.resize(info_.width, info_.height);
      if (!(direct_ && read_chunk_directly(offset))) {
        const core::H5Id fspace(h5_check(h5.H5Dget_space(ds_.get()), "H5Dget_space"));
        h5_check(h5.H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, offset, nullptr, count, nullptr),
                 "H5Sselect_hyperslab");
        const core::H5Id mspace(h5_check(h5.H5Screate_simple(3, count, nullptr), "H5Screate_simple"));
        chunks_.check(offset, count);  // damaged deflate chunks refused before libhdf5 decodes them
        h5_check(h5.H5Dread(ds_.get(), h5.H5T_NATIVE_UINT16_g, mspace.get(), fspace.get(), H5P_DEFAULT, full_.data()),
                 "H5Dread");
      }
    } catch (const core::Hdf5Exception& e) {
      throw Error("cannot read frame " + std::to_string(index) + " of '" + info_.path +
                  "': " + e.what());
    }
    if (!opt_.roi) {
      std::swap(out.pixels, full_);
      return;
    }
    const Rect& r = *opt_.roi;
    out.pixels.resize(r.width, r.height);
    for (int y = 0; y < r.height; ++y)
      std::copy(full_.row(r.y + y) + r.x, full_.row(r.y + y) + r.x + r.width, out.pixels.row(y));
  }

 private:
  core::H5Id file_;
  core::H5Id ds_;
  // The frame at `offset` from the checked chunk's bytes into full_; false when the
  // chunk is not stored (HDF5 then gives the fill value).
  bool read_chunk_directly(const hsize_t* offset) {
    if (!chunks_.read_whole_chunk(offset, chunk_bytes_)) return false;
    const std::size_t n = static_cast<std::size_t>(info_.width) * static_cast<std::size_t>(info_.height);
    std::uint16_t* dst = full_.data();
    if (chunks_.element_bytes() == 1) {
      std::copy(chunk_bytes_.begin(), chunk_bytes_.begin() + static_cast<std::ptrdiff_t>(n), dst);
    } else {
      std::memcpy(dst, chunk_bytes_.data(), n * sizeof(std::uint16_t));
    }
    return true;
  }

  core::ChunkCheck chunks_{ds_.get(), "the image stack in '" + info_.path + "'"};
  bool direct_ = false;
  std::vector<unsigned char> chunk_bytes_;
  Image<std::uint16_t> full_;
};

// ------------------------------------------------------------------ prefetch
class PrefetchSource : public FrameSource {
 public:
  PrefetchSource(std::unique_ptr<FrameSource> inner, int depth)
      : inner_(std::move(inner)), depth_(std::max(depth, 1)) {
    worker_ = std::thread([this] { run(); });
  }
  ~PrefetchSource() override {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    worker_.join();
  }
  const MovieInfo& info() const override { return inner_->info(); }
  std::int64_t selected_count() const override { return inner_->selected_count(); }
  std::int64_t frames_lost() const override {
    std::lock_guard lock(mutex_);
    return lost_;
  }
  double fps() const override { return inner_->fps(); }
  int width() const override { return inner_->width(); }
  int height() const override { return inner_->height(); }
  bool next(Frame& out) override {
    std::unique_lock lock(mutex_);
    cv_.wait(lock, [this] { return !queue_.empty() || done_; });
    if (!queue_.empty()) {
      out = std::move(queue_.front());
      queue_.pop_front();
      cv_.notify_all();
      return true;
    }
    if (error_) std::rethrow_exception(error_);
    return false;
  }

 private:
  void run() {
    try {
      for (;;) {
        Frame f;
        if (!inner_->next(f)) break;
        std::unique_lock lock(mutex_);
        cv_.wait(lock, [this] { return static_cast<int>(queue_.size()) < depth_ || stop_; });
        if (stop_) return;
        queue_.push_back(std::move(f));
        cv_.notify_all();
      }
    } catch (...) {
      std::lock_guard lock(mutex_);
      error_ = std::current_exception();
    }
    std::lock_guard lock(mutex_);
    lost_ = inner_->frames_lost();
    done_ = true;
    cv_.notify_all();
  }
  std::unique_ptr<FrameSource> inner_;
  int depth_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Frame> queue_;
  std::exception_ptr error_;
  std::int64_t lost_ = 0;
  bool done_ = false, stop_ = false;
  std::thread worker_;
};

}  // namespace

void split_hdf5_path(const std::string& path, std::string& file, std::string& dataset) {
  // "file.h5:/dataset" (the colon must be followed by '/').
  const auto pos = path.rfind(":/");
  if (pos != std::string::npos && pos > 0 && !fs::exists(path)) {
    file = path.substr(0, pos);
    dataset = path.substr(pos + 1);
  } else {
    file = path;
    dataset.clear();
  }
}

std::unique_ptr<FrameSource> open_movie(const std::string& path, const SourceOptions& options) {
  if (path.find('%') != std::string::npos && !fs::exists(path))
    return SequenceSource::open(path, options);
  std::string file, dataset;
  split_hdf5_path(path, file, dataset);
  if (!fs::exists(file)) throw Error("input '" + file + "' does not exist");
  if (fs::is_directory(file)) return SequenceSource::open(file, options);
  if (is_hdf5_file(file)) return Hdf5Source::open(file, dataset, options);
  {
    // A file named .h5 that is not HDF5 (e.g. text) is not "an unreadable video".
    std::string ext = fs::path(file).extension().string();
    for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (ext == ".h5" || ext == ".hdf5")
      throw Error("input '" + file + "' is named like an HDF5 file but is not one (no HDF5 signature)");
  }
  if (fs::file_size(file) == 0) throw Error("input '" + file + "' is empty (0 bytes)");
  if (has_image_extension(file) && !fs::path(file).extension().string().empty()) {
    // A single image is a one-frame sequence.
    MovieInfo info;
    const cv::Mat first = read_image(file);
    info.path = file;
    info.kind = "image-sequence";
    info.codec = fs::path(file).extension().string().substr(1);
    info.frame_count = 1;
    info.width = first.cols;
    info.height = first.rows;
    info.bit_depth = depth_bits(first.depth());
    return std::make_unique<SequenceSource>(info, std::vector<std::string>{file}, first.depth(),
                                            options);
  }
  return std::make_unique<VideoSource>(file, options);
}

MovieInfo probe_movie(const std::string& path) { return open_movie(path, {})->info(); }

std::unique_ptr<FrameSource> prefetch(std::unique_ptr<FrameSource> source, int depth) {
  return std::make_unique<PrefetchSource>(std::move(source), depth);
}

}  // namespace shakelab::vision
