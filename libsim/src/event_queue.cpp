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

std::unique_ptr<EventQueue> make_queue(QueueKind kind) {
  if (kind == QueueKind::kLinear) return std::make_unique<LinearQueue>();
  return std::make_unique<HeapQueue>();
}

}  // namespace shakelab::sim
