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
// images, mask and field) are in flight; submit() waits for a free slot.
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

  // Copies the pair (and the mask, if any: it may change from pair to pair) into a
  // free slot and queues it; waits while `capacity` pairs are in flight. Rethrows the
  // first error of an analysis or of the sink.
  void submit(const FloatImage& a, const FloatImage& b, const MaskImage* mask, std::int64_t frame_a,
              std::int64_t frame_b);
  // Waits until every submitted pair has gone through the sink; rethrows the first
  // error. No submit() after finish().
  void finish();

  int workers() const { return static_cast<int>(workers_.size()); }
  int capacity() const { return static_cast<int>(slots_.size()); }

 private:
  struct Slot {
    FloatImage a, b;
    MaskImage mask;
    bool has_mask = false;
    Result result;
  };
  void work_loop(int worker);
  void sink_loop();
  void fail(std::exception_ptr e);  // with m_ held

  const PivAnalyzer single_;  // one thread per pair
  Sink sink_;
  std::vector<std::unique_ptr<Slot>> slots_;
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
