#include "shakelab/sim/event_queue.hpp"

#include <limits>

namespace shakelab::sim {

void HeapQueue::reset(int n) {
  t_.assign(static_cast<std::size_t>(n), std::numeric_limits<double>::infinity());
  heap_.resize(static_cast<std::size_t>(n));
  pos_.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    heap_[static_cast<std::size_t>(i)] = {std::numeric_limits<double>::infinity(), i};
    pos_[static_cast<std::size_t>(i)] = i;
  }
}

void HeapQueue::sift_up(int pos) {
  const Node p = heap_[static_cast<std::size_t>(pos)];
  while (pos > 0) {
    const int parent = (pos - 1) / 2;
    const Node q = heap_[static_cast<std::size_t>(parent)];
    if (!less(p, q)) break;
    heap_[static_cast<std::size_t>(pos)] = q;
    pos_[static_cast<std::size_t>(q.id)] = pos;
    pos = parent;
  }
  heap_[static_cast<std::size_t>(pos)] = p;
  pos_[static_cast<std::size_t>(p.id)] = pos;
}

void HeapQueue::sift_down(int pos) {
  const int n = static_cast<int>(heap_.size());
  const Node p = heap_[static_cast<std::size_t>(pos)];
  for (;;) {
    int child = 2 * pos + 1;
    if (child >= n) break;
    if (child + 1 < n && less(heap_[static_cast<std::size_t>(child + 1)], heap_[static_cast<std::size_t>(child)])) ++child;
    const Node c = heap_[static_cast<std::size_t>(child)];
    if (!less(c, p)) break;
    heap_[static_cast<std::size_t>(pos)] = c;
    pos_[static_cast<std::size_t>(c.id)] = pos;
    pos = child;
  }
  heap_[static_cast<std::size_t>(pos)] = p;
  pos_[static_cast<std::size_t>(p.id)] = pos;
}

void HeapQueue::set(int particle, double t) {
  const double old = t_[static_cast<std::size_t>(particle)];
  t_[static_cast<std::size_t>(particle)] = t;
  const int pos = pos_[static_cast<std::size_t>(particle)];
  heap_[static_cast<std::size_t>(pos)].t = t;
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
