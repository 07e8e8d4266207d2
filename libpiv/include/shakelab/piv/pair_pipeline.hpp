#pragma once
// Pair-level parallelism for a movie: several pairs analysed at once, one thread
// each, their results handed on in pair order.
//
// Why: splitting one pair's windows between two threads scales only 1.5-1.7x on 2
// cores (docs/benchmarks.md: the threads share one pair's images and FFT buffers
// through the memory bus and meet at every pass boundary, ~10 times per pair); two
// pairs on two threads share nothing but the read-only FFT plans and synchronise
// once per pair. The field of a pair does not depend on the thread count
// (PivAnalyzer computes every window the same way on any thread), so the output is
// identical to a one-thread run's.
//
// Memory is bounded, not growing with the movie: at most `capacity` pairs (their two
// images, mask and field) are in flight; submit() waits for a free slot. Images
// handed over shared (PairStream::a_shared()) are held, not copied: on a movie each
// frame is the second image of one pair and the first of the next, converted once.
// The workers' scratch images (PivWorkspace) are sized on the submitting thread at
// the first pair, so that they come from that thread's heap (tools/app.cpp puts the
// main thread's heap in huge pages: a 4 KiB page first touched costs 10-15 us on the
// development machine, and two workspaces are 32 MB at 1024^2).
//
// Thread-safety: submit() and finish() from one thread (the producer); `sink` runs on
// the pipeline's own thread, one pair at a time, in the order the pairs were submitted.
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "shakelab/piv/analysis.hpp"

namespace shakelab::piv {

class PairPipeline {
 public:
  // One analysed pair as the sink sees it (valid during the sink call only).
  struct Result {
    std::int64_t sequence = 0;  // 0, 1, ... in submission order
    std::int64_t frame_a = 0, frame_b = 0;
    const FloatImage* a = nullptr;  // the pair's first image (background of a picture)
    std::shared_ptr<const FloatImage> a_shared;  // the same, to keep past the sink call
    VectorField field;              // the sink may move it away
    PivSummary summary;
  };
  using Sink = std::function<void(Result&)>;

  // `workers` threads (>= 1), each analysing whole pairs with a one-thread copy of
  // `analyzer` (same plans); `capacity` pairs in flight at most (>= workers; 0: 2 x
  // workers, so that every worker has the next pair waiting while results wait to be
  // written). `analyzer` must outlive the pipeline.
  PairPipeline(const PivAnalyzer& analyzer, int workers, Sink sink, int capacity = 0);
  // Stops at once: pairs not yet analysed or written are dropped (after an error;
  // call finish() to keep them).
  ~PairPipeline();
  PairPipeline(const PairPipeline&) = delete;
  PairPipeline& operator=(const PairPipeline&) = delete;

  // Queues the pair, holding the two images until the sink has run (they must not
  // be written meanwhile), and copies the mask, if any (it may change from pair to
  // pair); waits while `capacity` pairs are in flight. Rethrows the first error of an
  // analysis or of the sink.
  void submit(std::shared_ptr<const FloatImage> a, std::shared_ptr<const FloatImage> b, const MaskImage* mask,
              std::int64_t frame_a, std::int64_t frame_b);
  // The same with copies of the two images (into the slot's own buffers, reused).
  void submit(const FloatImage& a, const FloatImage& b, const MaskImage* mask, std::int64_t frame_a,
              std::int64_t frame_b);
  // Waits until every submitted pair has gone through the sink; rethrows the first
  // error. No submit() after finish().
  void finish();

  int workers() const { return static_cast<int>(workers_.size()); }
  int capacity() const { return static_cast<int>(slots_.size()); }

 private:
  struct Slot {
    std::shared_ptr<const FloatImage> a, b;  // the pair (shared, or own_a/own_b)
    FloatImage own_a, own_b;                 // copies (submit by reference)
    MaskImage mask;
    bool has_mask = false;
    Result result;
  };
  Slot* take_slot();                   // waits for a free slot; rethrows errors
  void queue(Slot* s, const MaskImage* mask, std::int64_t frame_a, std::int64_t frame_b);
  void work_loop(int worker);
  void sink_loop();
  void fail(std::exception_ptr e);  // with m_ held

  const PivAnalyzer single_;  // one thread per pair
  Sink sink_;
  std::vector<std::unique_ptr<Slot>> slots_;
  std::vector<std::unique_ptr<PivWorkspace>> spaces_;  // one per worker
  bool sized_ = false;                                  // spaces_ sized (first submit)
  std::mutex m_;
  std::condition_variable cv_;
  std::vector<Slot*> free_;
  std::vector<Slot*> todo_;                  // FIFO (front = oldest; small)
  std::map<std::int64_t, Slot*> done_;       // analysed, waiting for their turn
  std::int64_t submitted_ = 0, sunk_ = 0;
  bool closing_ = false, stop_ = false;
  std::exception_ptr error_;
  std::vector<std::thread> workers_;
  std::thread sink_thread_;
};

}  // namespace shakelab::piv
