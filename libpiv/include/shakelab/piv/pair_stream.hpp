#pragma once
// Frame pairs (i, i + gap) of any FrameSource, as float images for PIV, in order:
// the streaming input of `shakelab piv` (memory: gap + 1 frames) and of an ensemble
// analysis, which reads every pair once per pass.
//
// A stream made for several passes (cache_bytes > 0) keeps a memory copy of the
// converted frames when the selection fits in cache_bytes, and later passes replay
// it, so a simulation file is rendered (and a movie decoded) once, not once per
// pass; a longer selection is read again from a fresh source (`open` is called
// again). A single-pass stream (cache_bytes = 0) holds gap + 1 frames.
//
// The converted frames are shared, not copied: a_shared()/b_shared() hand out the
// ring's own buffers (read-only), which a consumer on another thread (PairPipeline)
// may hold past next(); a buffer goes back to the stream's pool, to be converted
// into again, only when its last holder lets go (so a movie on N threads converts
// every frame once and copies none, and the buffers are reused, not page-faulted
// in afresh: a 1024^2 float frame is 4 MB).
//
// Thread-safety: one stream, one thread; the shared buffers may be read and
// released on any thread.
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include "shakelab/piv/analysis.hpp"
#include "shakelab/vision/frame_source.hpp"

namespace shakelab::piv {

class PairStream {
 public:
  using Opener = std::function<std::unique_ptr<vision::FrameSource>()>;
  static constexpr std::int64_t kDefaultCacheBytes = std::int64_t{512} << 20;

  // Opens the source once now. gap >= 1 (SHAKELAB_ASSERT; callers validate options).
  PairStream(Opener open, int gap, std::int64_t cache_bytes = 0);
  const vision::FrameSource& source() const { return *src_; }
  int width() const { return width_; }
  int height() const { return height_; }
  // Pairs the selection gives (selected frames - gap, at least 0).
  std::int64_t expected_pairs() const;

  // Advances to the next pair; false past the last one. a(), b() and the frame
  // numbers stay valid until the next call.
  bool next();
  const FloatImage& a() const { return *ring_.front().image; }
  const FloatImage& b() const { return *ring_.back().image; }
  // The same images, shared: never written again while held.
  std::shared_ptr<const FloatImage> a_shared() const { return ring_.front().image; }
  std::shared_ptr<const FloatImage> b_shared() const { return ring_.back().image; }
  std::int64_t frame_a() const { return ring_.front().index; }
  std::int64_t frame_b() const { return ring_.back().index; }
  // Back to before the first pair (replays the cache, or re-opens the source).
  void rewind();
  // How many times the source was opened (1 while the cache serves every pass).
  int opens() const { return opens_; }

  // The pairs as PivAnalyzer::PairSource for analyze_ensemble: pair 0 rewinds, so
  // each pass starts from the first pair. The stream must outlive the callable.
  PivAnalyzer::PairSource pair_source();

 private:
  struct Entry {
    std::int64_t index = 0;
    std::shared_ptr<FloatImage> image;
  };
  // Buffers whose holders have all let go (thread-safe: the deleter of a shared
  // buffer runs on whichever thread drops it last).
  struct Pool {
    std::mutex m;
    std::vector<std::unique_ptr<FloatImage>> free;
  };
  std::shared_ptr<FloatImage> fresh_buffer();
  bool pull(Entry& e);

  Opener open_;
  int gap_;
  std::int64_t cache_bytes_;
  std::shared_ptr<Pool> pool_ = std::make_shared<Pool>();
  std::unique_ptr<vision::FrameSource> src_;
  int width_ = 0, height_ = 0, opens_ = 0;
  std::deque<Entry> ring_;
  vision::Frame frame_;
  // Cache of the converted frames (valid when complete_cache_).
  std::vector<Entry> cache_;
  bool caching_ = true, complete_cache_ = false;
  std::size_t replay_ = 0;
  bool replaying_ = false;
  std::int64_t pairs_delivered_ = 0;
};

}  // namespace shakelab::piv
