#pragma once
// A FrameSource over frames held in memory, for library tests that must not go
// through files or the CLI. Counts how often frames are delivered.
#include <cstdint>
#include <utility>
#include <vector>

#include "shakelab/vision/frame_source.hpp"

namespace shakelab::test {

class MemorySource : public vision::FrameSource {
 public:
  MemorySource(std::vector<vision::Frame> frames, double fps, double drive_hz = 0)
      : frames_(std::move(frames)), fps_(fps) {
    info_.path = "memory";
    info_.kind = "memory";
    info_.frame_count = static_cast<std::int64_t>(frames_.size());
    info_.width = frames_.empty() ? 0 : frames_.front().width();
    info_.height = frames_.empty() ? 0 : frames_.front().height();
    info_.bit_depth = frames_.empty() ? 8 : frames_.front().bit_depth;
    info_.drive_hz = drive_hz;
  }
  const vision::MovieInfo& info() const override { return info_; }
  bool next(vision::Frame& out) override {
    if (next_ >= frames_.size()) return false;
    out = frames_[next_++];
    ++delivered_;
    return true;
  }
  std::int64_t selected_count() const override { return static_cast<std::int64_t>(frames_.size()); }
  double fps() const override { return fps_; }
  int width() const override { return info_.width; }
  int height() const override { return info_.height; }
  static inline std::int64_t delivered_ = 0;  // frames delivered by all MemorySources

 private:
  std::vector<vision::Frame> frames_;
  double fps_;
  vision::MovieInfo info_;
  std::size_t next_ = 0;
};

}  // namespace shakelab::test
