#include "shakelab/piv/pair_pipeline.hpp"

#include <algorithm>

#include "shakelab/core/error.hpp"

namespace shakelab::piv {

PairPipeline::PairPipeline(const PivAnalyzer& analyzer, int workers, Sink sink, int capacity)
    : single_(analyzer.with_threads(1)), sink_(std::move(sink)) {
  SHAKELAB_ASSERT(workers >= 1);
  if (capacity <= 0) capacity = 2 * workers;
  capacity = std::max(capacity, workers);
  for (int i = 0; i < capacity; ++i) {
    slots_.push_back(std::make_unique<Slot>());
    free_.push_back(slots_.back().get());
  }
  for (int t = 0; t < workers; ++t) spaces_.push_back(std::make_unique<PivWorkspace>());
  try {
    for (int t = 0; t < workers; ++t) workers_.emplace_back([this, t] { work_loop(t); });
    sink_thread_ = std::thread([this] { sink_loop(); });
  } catch (...) {
    {
      std::lock_guard<std::mutex> lock(m_);
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& w : workers_) w.join();
    throw;
  }
}

PairPipeline::~PairPipeline() {
  {
    std::lock_guard<std::mutex> lock(m_);
    stop_ = true;
  }
  cv_.notify_all();
  for (auto& w : workers_) w.join();
  if (sink_thread_.joinable()) sink_thread_.join();
}

void PairPipeline::fail(std::exception_ptr e) {
  if (!error_) error_ = std::move(e);
  stop_ = true;
}

PairPipeline::Slot* PairPipeline::take_slot() {
  std::unique_lock<std::mutex> lock(m_);
  SHAKELAB_ASSERT(!closing_);
  cv_.wait(lock, [&] { return !free_.empty() || error_; });
  if (error_) std::rethrow_exception(error_);
  Slot* s = free_.back();
  free_.pop_back();
  return s;
}

void PairPipeline::queue(Slot* s, const MaskImage* mask, std::int64_t frame_a, std::int64_t frame_b) {
  if (!sized_) {
    // Before any worker has seen a pair: the scratch images come from this
    // thread's heap (see the class comment), not from the workers' own arenas.
    // The sizes analyze() gives them (image-sized; it resizes them itself anyway),
    // and only those it uses: deformed images with deformation, B-spline
    // coefficients with B-spline deformation.
    const int w = s->a->width(), h = s->a->height();
    const PivOptions& o = single_.options();
    for (auto& ws : spaces_) {
      if (!o.deform) continue;
      ws->deformed_a.resize(w, h);
      ws->deformed_b.resize(w, h);
      if (o.interpolation == Interpolation::kBSpline) {
        ws->coeff_a.resize(w, h);
        ws->coeff_b.resize(w, h);
      }
    }
    sized_ = true;
  }
  s->has_mask = mask != nullptr && !mask->empty();
  if (s->has_mask) s->mask = *mask;
  s->result.frame_a = frame_a;
  s->result.frame_b = frame_b;
  s->result.a = s->a.get();
  s->result.a_shared = s->a;
  {
    std::lock_guard<std::mutex> lock(m_);
    s->result.sequence = submitted_++;
    todo_.push_back(s);
  }
  cv_.notify_all();
}

void PairPipeline::submit(std::shared_ptr<const FloatImage> a, std::shared_ptr<const FloatImage> b,
                          const MaskImage* mask, std::int64_t frame_a, std::int64_t frame_b) {
  SHAKELAB_ASSERT(a && b);
  Slot* s = take_slot();
  // The slot is this thread's until queued.
  s->a = std::move(a);
  s->b = std::move(b);
  queue(s, mask, frame_a, frame_b);
}

void PairPipeline::submit(const FloatImage& a, const FloatImage& b, const MaskImage* mask, std::int64_t frame_a,
                          std::int64_t frame_b) {
  Slot* s = take_slot();
  // Copies outside the lock into the slot's own buffers (reused from pair to pair:
  // no fresh 4 MB allocations), held without ownership.
  s->own_a = a;
  s->own_b = b;
  s->a = std::shared_ptr<const FloatImage>(std::shared_ptr<void>(), &s->own_a);
  s->b = std::shared_ptr<const FloatImage>(std::shared_ptr<void>(), &s->own_b);
  queue(s, mask, frame_a, frame_b);
}

void PairPipeline::finish() {
  std::unique_lock<std::mutex> lock(m_);
  closing_ = true;
  cv_.notify_all();
  cv_.wait(lock, [&] { return sunk_ == submitted_ || error_; });
  if (error_) std::rethrow_exception(error_);
}

void PairPipeline::work_loop(int worker) {
  PivWorkspace& ws = *spaces_[static_cast<std::size_t>(worker)];  // reused from pair to pair
  std::unique_lock<std::mutex> lock(m_);
  for (;;) {
    cv_.wait(lock, [&] { return stop_ || !todo_.empty() || closing_; });
    if (stop_ || todo_.empty()) return;  // stopped, or closing with nothing left
    Slot* s = todo_.front();
    todo_.erase(todo_.begin());
    lock.unlock();
    std::exception_ptr err;
    try {
      s->result.summary = PivSummary{};
      s->result.field = single_.analyze(*s->a, *s->b, s->has_mask ? &s->mask : nullptr, &s->result.summary, &ws);
    } catch (...) {
      err = std::current_exception();
    }
    lock.lock();
    if (err)
      fail(err);
    else
      done_.emplace(s->result.sequence, s);
    cv_.notify_all();
  }
}

void PairPipeline::sink_loop() {
  std::unique_lock<std::mutex> lock(m_);
  for (;;) {
    cv_.wait(lock, [&] { return stop_ || done_.count(sunk_) || (closing_ && sunk_ == submitted_); });
    if (stop_ || !done_.count(sunk_)) return;
    const auto it = done_.find(sunk_);
    Slot* s = it->second;
    done_.erase(it);
    lock.unlock();
    std::exception_ptr err;
    try {
      sink_(s->result);
    } catch (...) {
      err = std::current_exception();
    }
    lock.lock();
    if (err) {
      fail(err);
    } else {
      ++sunk_;
      // The images go back to their owner (PairStream's pool) now, not when the
      // slot is next used.
      s->a.reset();
      s->b.reset();
      s->result.a = nullptr;
      s->result.a_shared.reset();
      free_.push_back(s);
    }
    cv_.notify_all();
  }
}

}  // namespace shakelab::piv
