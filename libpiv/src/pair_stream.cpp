#include "shakelab/piv/pair_stream.hpp"

#include "shakelab/vision/error.hpp"

namespace shakelab::piv {

PairStream::PairStream(Opener open, int gap, std::int64_t cache_bytes)
    : open_(std::move(open)), gap_(gap), cache_bytes_(cache_bytes) {
  SHAKELAB_ASSERT(gap_ >= 1);
  src_ = open_();
  ++opens_;
  width_ = src_->width();
  height_ = src_->height();
  const std::int64_t bytes = src_->selected_count() * width_ * height_ * static_cast<std::int64_t>(sizeof(float));
  caching_ = cache_bytes_ > 0 && bytes <= cache_bytes_;
}

std::int64_t PairStream::expected_pairs() const { return std::max<std::int64_t>(0, src_->selected_count() - gap_); }

bool PairStream::pull(Entry& e) {
  if (replaying_) {
    if (replay_ >= cache_.size()) return false;
    const Entry& c = cache_[replay_++];
    e.index = c.index;
    e.image = c.image;
    return true;
  }
  if (!src_->next(frame_)) {
    if (caching_) complete_cache_ = true;
    return false;
  }
  e.index = frame_.index;
  to_float(frame_.pixels.view(), frame_.bit_depth, e.image);
  if (caching_) cache_.push_back(e);
  return true;
}

bool PairStream::next() {
  // The frame that leaves the ring lends its image buffer to the next one converted:
  // a fresh 4 MB float image per frame (1024^2) is mapped and page-faulted anew by
  // the kernel and zero-filled by the vector before to_float overwrites it.
  Entry spare{0, {}};
  if (static_cast<int>(ring_.size()) > gap_) {
    spare = std::move(ring_.front());
    ring_.pop_front();
  }
  while (static_cast<int>(ring_.size()) <= gap_) {
    Entry e = std::move(spare);
    spare = Entry{0, {}};
    if (!pull(e)) return false;
    ring_.push_back(std::move(e));
  }
  ++pairs_delivered_;
  return true;
}

void PairStream::rewind() {
  ring_.clear();
  pairs_delivered_ = 0;
  if (complete_cache_) {
    replaying_ = true;
    replay_ = 0;
    return;
  }
  // Not (yet) all in memory: read again from the start.
  cache_.clear();
  src_ = open_();
  ++opens_;
}

PivAnalyzer::PairSource PairStream::pair_source() {
  return [this](std::int64_t k, FloatImage& a, FloatImage& b) {
    if (k == 0 && pairs_delivered_ > 0) rewind();
    if (!next()) return false;
    a = this->a();
    b = this->b();
    return true;
  };
}

}  // namespace shakelab::piv
