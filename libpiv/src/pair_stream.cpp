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

// A buffer from the pool (one that every holder has let go of), or a new one. Its
// deleter hands it back to the pool instead of freeing it: a fresh 4 MB float image
// per frame (1024^2) is mapped and page-faulted anew by the kernel and zero-filled
// by the vector before to_float overwrites it.
std::shared_ptr<FloatImage> PairStream::fresh_buffer() {
  std::unique_ptr<FloatImage> img;
  {
    std::lock_guard<std::mutex> lock(pool_->m);
    if (!pool_->free.empty()) {
      img = std::move(pool_->free.back());
      pool_->free.pop_back();
    }
  }
  if (!img) img = std::make_unique<FloatImage>();
  // The deleter keeps the pool alive: a holder may outlive the stream.
  return std::shared_ptr<FloatImage>(img.release(), [pool = pool_](FloatImage* p) {
    std::unique_ptr<FloatImage> back(p);
    std::lock_guard<std::mutex> lock(pool->m);
    pool->free.push_back(std::move(back));
  });
}

bool PairStream::pull(Entry& e) {
  if (replaying_) {
    if (replay_ >= cache_.size()) return false;
    e = cache_[replay_++];  // shared: cached frames are never written again
    return true;
  }
  if (!src_->next(frame_)) {
    if (caching_) complete_cache_ = true;
    return false;
  }
  e.index = frame_.index;
  e.image = fresh_buffer();
  to_float(frame_.pixels.view(), frame_.bit_depth, *e.image);
  if (caching_) cache_.push_back(e);
  return true;
}

bool PairStream::next() {
  // The frame that leaves the ring goes back to the pool once nobody holds it (at
  // once on one thread): the next frame is converted into it.
  if (static_cast<int>(ring_.size()) > gap_) ring_.pop_front();
  while (static_cast<int>(ring_.size()) <= gap_) {
    Entry e;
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
