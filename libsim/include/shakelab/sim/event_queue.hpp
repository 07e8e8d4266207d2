#pragma once
// The event calendar: one entry per particle (the earliest of that particle's
// predicted events), keyed by (time, particle index) so that the order is total
// and runs are deterministic. Stale events are not removed from here: the
// simulator checks the partner's collision counter when an entry comes due.
//
// Three implementations behind one narrow interface: an indexed 4-ary heap
// (O(log N) update, O(1) top; Rapaport's complete-tree calendar in heap form), a
// calendar of time buckets (O(1) update, for large N) and a linear scan (O(N) top),
// the obviously correct reference the others are tested against. All three give
// the same top after any sequence of updates. Not thread-safe.
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

namespace shakelab::sim {

class EventQueue {
 public:
  virtual ~EventQueue() = default;
  virtual void reset(int n) = 0;  // n particles, all at time +inf
  virtual void set(int particle, double t) = 0;
  virtual int top() const = 0;  // particle with the earliest (t, index)
  virtual double top_time() const = 0;
  virtual double time(int particle) const = 0;
  // A particle whose entry is likely to be the top after the present top is
  // rescheduled (for prefetching only: no result depends on it); -1 if none.
  virtual int likely_next() const { return -1; }
  // Hints that particle's entry is about to be updated (no result depends on them):
  // stage 0 requests its own record, stage 1 (once that has arrived) what an update
  // will touch besides.
  virtual void prefetch(int /*particle*/, int /*stage*/) const {}
};

class HeapQueue final : public EventQueue {
 public:
  void reset(int n) override;
  void set(int particle, double t) override;
  int top() const override { return node(0).id; }
  double top_time() const override { return node(0).t; }
  double time(int particle) const override { return node(pos_[static_cast<std::size_t>(particle)]).t; }
  // The smallest of the root's children: the top once the root has moved down.
  int likely_next() const override {
    if (n_ < 2) return -1;
    int best = 1;
    for (int c = 2; c <= kArity && c < n_; ++c) best = less(node(c), node(best)) ? c : best;
    return node(best).id;
  }

 private:
  // A 4-ary heap (issue 14): half the levels of a binary heap, and the four
  // children of a node share one 64-byte cache line (node k lives at nodes_[off_ +
  // k], off_ chosen so that node 1 starts a line), so a sift-down step costs one
  // line fetch. Nodes carry their key: sifting compares neighbouring nodes in one
  // array instead of chasing particle indices into t_. The order is the same total
  // (time, index) order as before, so the top is the same for any arity.
  static constexpr int kArity = 4;
  struct Node {
    double t;
    int id;
  };
  // Bitwise, not short-circuit: the compiler then picks the smaller child with
  // conditional moves instead of a branch that is mispredicted every other time.
  static bool less(const Node& a, const Node& b) { return (a.t < b.t) | ((a.t == b.t) & (a.id < b.id)); }
  Node& node(int k) { return nodes_[static_cast<std::size_t>(off_ + k)]; }
  const Node& node(int k) const { return nodes_[static_cast<std::size_t>(off_ + k)]; }
  void sift_up(int pos);
  void sift_down(int pos);
  // Keys live in the nodes only (issue 14, third pass: a separate array of times by
  // particle cost one more cache miss per update at large N).
  std::vector<Node> nodes_;
  int off_ = 0, n_ = 0;
  std::vector<int> pos_;
};

class LinearQueue final : public EventQueue {
 public:
  void reset(int n) override { t_.assign(static_cast<std::size_t>(n), std::numeric_limits<double>::infinity()); }
  void set(int particle, double t) override { t_[static_cast<std::size_t>(particle)] = t; }
  int top() const override;
  double top_time() const override { return t_[static_cast<std::size_t>(top())]; }
  double time(int particle) const override { return t_[static_cast<std::size_t>(particle)]; }

 private:
  std::vector<double> t_;
};

// A calendar queue (issue 14, fifth pass; Brown, Commun. ACM 31, 1220 (1988), in the
// form of Paul, J. Comput. Phys. 221, 615 (2007) and Smallenburg's EDMD): the times
// from base_ on are cut into nb_ buckets of width w_ (one "year"); a particle whose
// time falls in a later bucket than the current one sits in that bucket's doubly
// linked list (O(1) insert and removal, no order), one beyond the year (or at +inf)
// in an overflow list, and the current bucket's particles in a small binary heap
// ordered by (time, index). The bucket of a time is a monotone function of it, so
// every listed particle is strictly later than every one in the small heap, and the
// heap's top is the global (time, index) minimum: the same top as HeapQueue's, tie
// for tie. When the small heap runs empty the next non-empty bucket is moved into
// it; when the year is used up, or the heap grows large (rates changed), every
// particle is re-bucketed with a width from the present times (O(N), once per year,
// amortised by at least N updates between rebuilds). Until the first N updates after
// reset() (the first predictions), and whenever no time is finite, all particles sit
// in the heap (a plain heap, still exact).
class CalendarQueue final : public EventQueue {
 public:
  // per_bucket: the mean number of events a bucket holds when it comes due; span:
  // the year's length in mean times to a particle's next event.
  explicit CalendarQueue(double per_bucket = 4.0, double span = 4.0) : per_bucket_(per_bucket), span_(span) {}
  void reset(int n) override;
  void set(int particle, double t) override;
  int top() const override { return heap_.empty() ? 0 : heap_[0].id; }
  double top_time() const override { return heap_.empty() ? std::numeric_limits<double>::infinity() : heap_[0].t; }
  double time(int particle) const override { return e_[static_cast<std::size_t>(particle)].t; }
  int likely_next() const override;
  // Stage 0: the particle's entry; stage 1: its list neighbours' (a removal writes them).
  void prefetch(int particle, int stage) const override {
    const Entry& e = e_[static_cast<std::size_t>(particle)];
    if (stage == 0) {
      __builtin_prefetch(&e);
    } else if (e.prev != kInHeap) {
      if (e.prev >= 0) __builtin_prefetch(&e_[static_cast<std::size_t>(e.prev)]);
      if (e.next >= 0) __builtin_prefetch(&e_[static_cast<std::size_t>(e.next)]);
    }
  }
  // Diagnostics (tests, benchmarks).
  std::int64_t rebuilds() const { return rebuilds_; }
  int bucket_count() const { return nb_; }
  double bucket_width() const { return w_; }
  int current_bucket() const { return cur_; }
  int heap_size() const { return static_cast<int>(heap_.size()); }
  bool heap_only() const { return heap_only_; }

 private:
  static constexpr int kInHeap = std::numeric_limits<int>::min();
  // Per particle, 16 bytes: in a list, next (-1 at the end) and prev (the previous
  // particle, or -(2 + bucket) at the head, so that a removal needs no bucket field);
  // in the heap, prev = kInHeap and next = its place in heap_.
  struct Entry {
    double t;
    int next, prev;
  };
  struct Node {
    double t;
    int id;
  };
  static bool less(const Node& a, const Node& b) { return (a.t < b.t) | ((a.t == b.t) & (a.id < b.id)); }
  // Bucket of time t: nb_ (overflow) from year_end_ on and for +inf, else
  // floor((t - base_) / w_) clamped to nb_ - 1; at most cur_ means the heap.
  int bucket_of(double t) const {
    if (!(t < year_end_)) return nb_;
    const double x = (t - base_) * inv_w_;
    if (x < static_cast<double>(cur_) + 1.0) return cur_;
    return x >= static_cast<double>(nb_ - 1) ? nb_ - 1 : static_cast<int>(x);
  }
  void list_insert(int b, int p);
  void list_remove(int p);
  void heap_push(int p);
  void heap_remove(int pos);
  void heap_fix(int pos);  // after the key at pos changed
  void sift_up(int pos);
  void sift_down(int pos);
  void settle();   // refills an empty heap from the next bucket, or rebuilds
  void rebuild();  // re-buckets every particle around the earliest finite time
  double per_bucket_, span_;
  int n_ = 0, nb_ = 0, cur_ = 0;
  double base_ = 0, w_ = 1, inv_w_ = 1, year_end_ = -std::numeric_limits<double>::infinity();
  bool heap_only_ = true;
  std::int64_t sets_since_rebuild_ = 0, rebuilds_ = 0;
  std::vector<Entry> e_;     // by particle
  std::vector<int> head_;    // first particle of bucket b (nb_ = overflow), -1 if empty
  std::vector<Node> heap_;   // the current bucket, binary heap by (t, index)
};

enum class QueueKind { kHeap, kLinear, kCalendar };
std::unique_ptr<EventQueue> make_queue(QueueKind kind);

}  // namespace shakelab::sim
