// libshakelab_media.so: the only code linked against OpenCV's imgcodecs and
// videoio (see shakelab/vision/media.hpp for why it is a separate module).
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "shakelab/vision/media.hpp"

namespace {
namespace m = shakelab::vision::media;

class Capture final : public m::VideoCaptureImpl {
 public:
  bool open(const std::string& path, int api) override { return cap_.open(path, api); }
  bool is_opened() const override { return cap_.isOpened(); }
  double get(int prop) const override { return cap_.get(prop); }
  bool grab() override { return cap_.grab(); }
  bool read(cv::Mat& out) override { return cap_.read(out); }
  void release() override { cap_.release(); }

 private:
  cv::VideoCapture cap_;
};

class Writer final : public m::VideoWriterImpl {
 public:
  bool open(const std::string& path, int api, int fourcc, double fps, cv::Size size, bool color) override {
    return writer_.open(path, api, fourcc, fps, size, color);
  }
  bool is_opened() const override { return writer_.isOpened(); }
  void write(const cv::Mat& frame) override { writer_.write(frame); }
  void release() override { writer_.release(); }

 private:
  cv::VideoWriter writer_;
};

cv::Mat read_image(const std::string& path, int flags) { return cv::imread(path, flags); }
bool write_image(const std::string& path, const cv::Mat& image, const std::vector<int>& params) {
  return cv::imwrite(path, image, params);
}
m::VideoCaptureImpl* new_capture() { return new Capture; }
m::VideoWriterImpl* new_writer() { return new Writer; }

const m::Api kApi{m::kApiVersion, &read_image, &write_image, &new_capture, &new_writer};
}  // namespace

extern "C" __attribute__((visibility("default"))) const m::Api* shakelab_media_api_v1() { return &kApi; }
