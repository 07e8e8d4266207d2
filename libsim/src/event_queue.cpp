#include "shakelab/sim/event_queue.hpp"

#include <algorithm>
#include <cstdint>
#include <limits>

namespace shakelab::sim {

namespace {
// As kPrefetchMinParticles in simulation.cpp: 16 B nodes, 0.25 MB of heap, the
// size from which the lower levels no longer stay in the L2 cache beside the
// particle data.
constexpr int kPrefetchMinNodes = 16384;
}  // namespace

void HeapQueue::reset(int n) {
  n_ = n;
  // Room to shift the nodes so that node 1 starts a 64-byte line (the vector's
  // storage is 16-byte aligned; 16-byte nodes, 4 per line).
  nodes_.assign(static_cast<std::size_t>(n) + 4, Node{std::numeric_limits<double>::infinity(), 0});
  const auto addr = reinterpret_cast<std::uintptr_t>(nodes_.data());
  off_ = 0;
  while ((addr + static_cast<std::uintptr_t>(off_ + 1) * sizeof(Node)) % 64 != 0 && off_ < 3) ++off_;
  pos_.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    node(i) = {std::numeric_limits<double>::infinity(), i};
    pos_[static_cast<std::size_t>(i)] = i;
  }
}

void HeapQueue::sift_up(int pos) {
  const Node p = node(pos);
  while (pos > 0) {
    const int parent = (pos - 1) / kArity;
    const Node q = node(parent);
    if (!less(p, q)) break;
    node(pos) = q;
    pos_[static_cast<std::size_t>(q.id)] = pos;
    pos = parent;
  }
  node(pos) = p;
  pos_[static_cast<std::size_t>(p.id)] = pos;
}

void HeapQueue::sift_down(int pos) {
  const Node p = node(pos);
  for (;;) {
    const int first = kArity * pos + 1;
    if (first >= n_) break;
    const int last = std::min(first + kArity, n_);
    // The children's own children (one line each), fetched while this level is
    // compared, so that the next level's line is on its way (issue 14, fourth pass:
    // the bottom levels miss the L2 cache at large N; below kPrefetchMinNodes the
    // heap is cached and the hints only cost time: measured 4-8 % at N = 4 000).
    if (n_ >= kPrefetchMinNodes && kArity * (last - 1) + 1 < n_)
      for (int c = first; c < last; ++c) __builtin_prefetch(&node(kArity * c + 1));
    int child = first;
    for (int c = first + 1; c < last; ++c) child = less(node(c), node(child)) ? c : child;
    const Node c = node(child);
    if (!less(c, p)) break;
    node(pos) = c;
    pos_[static_cast<std::size_t>(c.id)] = pos;
    pos = child;
  }
  node(pos) = p;
  pos_[static_cast<std::size_t>(p.id)] = pos;
}

void HeapQueue::set(int particle, double t) {
  const int pos = pos_[static_cast<std::size_t>(particle)];
  const double old = node(pos).t;
  node(pos).t = t;
  if (t < old) sift_up(pos); else sift_down(pos);
}

int LinearQueue::top() const {
  int best = 0;
  for (int i = 1; i < static_cast<int>(t_.size()); ++i)
    if (t_[static_cast<std::size_t>(i)] < t_[static_cast<std::size_t>(best)]) best = i;
  return best;
}

// ---- CalendarQueue ---------------------------------------------------------

namespace {
constexpr double kInfTime = std::numeric_limits<double>::infinity();
}  // namespace

void CalendarQueue::reset(int n) {
  n_ = n;
  e_.assign(static_cast<std::size_t>(n), Entry{kInfTime, 0, kInHeap});
  // All at +inf: the heap in index order is a valid heap.
  heap_.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    heap_[static_cast<std::size_t>(i)] = {kInfTime, i};
    e_[static_cast<std::size_t>(i)].next = i;
  }
  heap_only_ = true;
  nb_ = 0;
  cur_ = 0;
  year_end_ = -kInfTime;
  head_.assign(1, -1);
  sets_since_rebuild_ = 0;
}

void CalendarQueue::list_insert(int b, int p) {
  Entry& e = e_[static_cast<std::size_t>(p)];
  int& h = head_[static_cast<std::size_t>(b)];
  e.next = h;
  e.prev = -(2 + b);
  if (h >= 0) e_[static_cast<std::size_t>(h)].prev = p;
  h = p;
}

void CalendarQueue::list_remove(int p) {
  const Entry& e = e_[static_cast<std::size_t>(p)];
  if (e.prev >= 0) e_[static_cast<std::size_t>(e.prev)].next = e.next;
  else head_[static_cast<std::size_t>(-(e.prev + 2))] = e.next;
  if (e.next >= 0) e_[static_cast<std::size_t>(e.next)].prev = e.prev;
}

void CalendarQueue::sift_up(int pos) {
  const Node x = heap_[static_cast<std::size_t>(pos)];
  while (pos > 0) {
    const int parent = (pos - 1) / 2;
    const Node q = heap_[static_cast<std::size_t>(parent)];
    if (!less(x, q)) break;
    heap_[static_cast<std::size_t>(pos)] = q;
    e_[static_cast<std::size_t>(q.id)].next = pos;
    pos = parent;
  }
  heap_[static_cast<std::size_t>(pos)] = x;
  e_[static_cast<std::size_t>(x.id)].next = pos;
}

void CalendarQueue::sift_down(int pos) {
  const int n = static_cast<int>(heap_.size());
  const Node x = heap_[static_cast<std::size_t>(pos)];
  for (;;) {
    int child = 2 * pos + 1;
    if (child >= n) break;
    if (child + 1 < n && less(heap_[static_cast<std::size_t>(child + 1)], heap_[static_cast<std::size_t>(child)]))
      ++child;
    const Node c = heap_[static_cast<std::size_t>(child)];
    if (!less(c, x)) break;
    heap_[static_cast<std::size_t>(pos)] = c;
    e_[static_cast<std::size_t>(c.id)].next = pos;
    pos = child;
  }
  heap_[static_cast<std::size_t>(pos)] = x;
  e_[static_cast<std::size_t>(x.id)].next = pos;
}

void CalendarQueue::heap_fix(int pos) {
  if (pos > 0 && less(heap_[static_cast<std::size_t>(pos)], heap_[static_cast<std::size_t>((pos - 1) / 2)]))
    sift_up(pos);
  else
    sift_down(pos);
}

void CalendarQueue::heap_push(int p) {
  Entry& e = e_[static_cast<std::size_t>(p)];
  e.prev = kInHeap;
  heap_.push_back({e.t, p});
  sift_up(static_cast<int>(heap_.size()) - 1);
}

void CalendarQueue::heap_remove(int pos) {
  const Node last = heap_.back();
  heap_.pop_back();
  if (pos == static_cast<int>(heap_.size())) return;
  heap_[static_cast<std::size_t>(pos)] = last;
  e_[static_cast<std::size_t>(last.id)].next = pos;
  heap_fix(pos);
}

void CalendarQueue::set(int particle, double t) {
  Entry& e = e_[static_cast<std::size_t>(particle)];
  e.t = t;
  ++sets_since_rebuild_;
  if (heap_only_) {
    heap_[static_cast<std::size_t>(e.next)].t = t;
    heap_fix(e.next);
  } else {
    const int b = bucket_of(t);
    if (e.prev == kInHeap) {
      if (b <= cur_) {
        heap_[static_cast<std::size_t>(e.next)].t = t;
        heap_fix(e.next);
      } else {
        heap_remove(e.next);
        list_insert(b, particle);
      }
    } else {
      list_remove(particle);
      if (b <= cur_) heap_push(particle);
      else list_insert(b, particle);
    }
  }
  settle();
}

void CalendarQueue::settle() {
  if (heap_only_) {
    // After the first predictions (N updates), or once a time is finite again.
    if (sets_since_rebuild_ >= n_ && !heap_.empty() && heap_[0].t < kInfTime) rebuild();
    return;
  }
  // The next bucket is moved in as soon as the heap holds only its top, so that the
  // runner-up (likely_next(), for prefetching) is always in the heap.
  while (heap_.size() < 2) {
    if (cur_ + 1 >= nb_) {
      if (heap_.empty()) rebuild();
      return;
    }
    ++cur_;
    // The next bucket comes due: its particles move into the heap.
    int p = head_[static_cast<std::size_t>(cur_)];
    head_[static_cast<std::size_t>(cur_)] = -1;
    while (p >= 0) {
      const int next = e_[static_cast<std::size_t>(p)].next;
      heap_push(p);
      p = next;
    }
  }
  // An oversized current bucket (the rates rose since the width was chosen):
  // re-bucket, at most once per N updates.
  if (static_cast<double>(heap_.size()) > 16 * per_bucket_ + 64 && sets_since_rebuild_ >= n_) rebuild();
}

void CalendarQueue::rebuild() {
  ++rebuilds_;
  sets_since_rebuild_ = 0;
  heap_.clear();
  // The width from the present times: the mean time to a particle's next event over
  // the number of particles is the mean spacing of events near the front.
  double tmin = kInfTime, sum = 0;
  int finite = 0;
  for (const Entry& e : e_)
    if (e.t < kInfTime) {
      tmin = std::min(tmin, e.t);
      ++finite;
    }
  if (finite == 0) {
    heap_only_ = true;
    nb_ = 0;
    cur_ = 0;
    year_end_ = -kInfTime;
    head_.assign(1, -1);
    for (int i = 0; i < n_; ++i) heap_push(i);
    return;
  }
  for (const Entry& e : e_)
    if (e.t < kInfTime) sum += e.t - tmin;
  const double mean = sum / finite;
  double w = per_bucket_ * mean / finite;
  if (!(w > 0) || !(w < kInfTime)) w = 1.0;  // all finite times equal: any width is exact
  // span_ mean times long, a power of two of buckets, at least 16, at most 2^22.
  int nb = 16;
  const double want = span_ * finite / per_bucket_;
  while (nb < (1 << 22) && nb < want) nb *= 2;
  heap_only_ = false;
  nb_ = nb;
  cur_ = 0;
  base_ = tmin;
  w_ = w;
  inv_w_ = 1.0 / w;
  year_end_ = base_ + nb_ * w_;
  head_.assign(static_cast<std::size_t>(nb_) + 1, -1);
  // In decreasing index order, so that each list runs in increasing index order.
  for (int i = n_ - 1; i >= 0; --i) {
    const int b = bucket_of(e_[static_cast<std::size_t>(i)].t);
    if (b <= cur_) heap_push(i);
    else list_insert(b, i);
  }
}

int CalendarQueue::likely_next() const {
  const int n = static_cast<int>(heap_.size());
  if (n >= 2) {
    if (n == 2 || less(heap_[1], heap_[2])) return heap_[1].id;
    return heap_[2].id;
  }
  return -1;
}

std::unique_ptr<EventQueue> make_queue(QueueKind kind) {
  if (kind == QueueKind::kLinear) return std::make_unique<LinearQueue>();
  if (kind == QueueKind::kCalendar) return std::make_unique<CalendarQueue>();
  return std::make_unique<HeapQueue>();
}

}  // namespace shakelab::sim
