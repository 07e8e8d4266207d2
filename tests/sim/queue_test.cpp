// The fast event calendar and cell-list pair search against their slow, obviously
// correct references.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <random>

#include "shakelab/sim/sim.hpp"
#include "sim_test_util.hpp"
#include "test_support.hpp"

namespace shakelab::sim {
namespace {

TEST(EventQueue, HeapMatchesLinearScan) {
  HeapQueue heap;
  LinearQueue ref;
  const int n = 257;
  heap.reset(n);
  ref.reset(n);
  std::mt19937_64 rng(test::test_seed(21));
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::uniform_real_distribution<double> t(0, 1);
  for (int k = 0; k < 20000; ++k) {
    const int p = pick(rng);
    // Coarse times make ties common: the (time, index) order must agree too.
    const double v = k % 3 ? std::floor(t(rng) * 16) / 16 : kInf;
    heap.set(p, v);
    ref.set(p, v);
    ASSERT_EQ(heap.top(), ref.top()) << "after " << k << " updates";
    ASSERT_EQ(heap.top_time(), ref.top_time());
  }
}

// The calendar queue (event_queue.hpp) against the linear scan and the heap: the
// same top, tie for tie, after every update. The driver takes the top and moves it
// later as the simulator does (so the calendar's buckets come due, its years end and
// it rebuilds), and between those updates moves other particles anywhere: earlier
// within the current bucket, across buckets, beyond the year, to +inf and back.
struct QueueTrio {
  CalendarQueue cal;
  HeapQueue heap;
  LinearQueue ref;
  explicit QueueTrio(int n) {
    cal.reset(n);
    heap.reset(n);
    ref.reset(n);
  }
  void set(int p, double t) {
    cal.set(p, t);
    heap.set(p, t);
    ref.set(p, t);
  }
  ::testing::AssertionResult same(long k) const {
    if (cal.top() != ref.top() || heap.top() != ref.top() || cal.top_time() != ref.top_time())
      return ::testing::AssertionFailure() << "after " << k << " updates: calendar top " << cal.top() << " at "
                                           << cal.top_time() << ", heap " << heap.top() << ", linear " << ref.top()
                                           << " at " << ref.top_time();
    return ::testing::AssertionSuccess();
  }
};

TEST(EventQueue, CalendarMatchesLinearScanOnRandomUpdates) {
  const int n = 257;
  QueueTrio q(n);
  const auto seed = test::test_seed(24);
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::uniform_real_distribution<double> t(0, 1);
  for (long k = 0; k < 40000; ++k) {
    const int p = pick(rng);
    // Coarse times make ties common; +inf a third of the time.
    const double v = k % 3 ? std::floor(t(rng) * 16) / 16 : kInf;
    q.set(p, v);
    ASSERT_TRUE(q.same(k)) << "seed " << seed;
  }
}

TEST(EventQueue, CalendarMatchesLinearScanLikeASimulation) {
  const int n = 500;
  QueueTrio q(n);
  const auto seed = test::test_seed(25);
  std::printf("seed %llu\n", static_cast<unsigned long long>(seed));
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::uniform_real_distribution<double> u(0, 1);
  std::exponential_distribution<double> gap(1.0);
  long k = 0;
  // The first predictions: every particle once (the calendar leaves heap-only mode).
  for (int i = 0; i < n; ++i, ++k) {
    q.set(i, gap(rng));
    ASSERT_TRUE(q.same(k));
  }
  EXPECT_FALSE(q.cal.heap_only());
  for (int step = 0; step < 200000; ++step) {
    const int top = q.ref.top();
    const double now = q.ref.top_time();
    ASSERT_LT(now, kInf);
    // The top moves on; the rate changes tenfold halfway (the width must adapt).
    const double scale = step < 100000 ? 1.0 : 0.1;
    const double r = u(rng);
    double next = now + scale * gap(rng);
    if (r < 0.02) next = now;                             // an event at once (a tie with the present)
    else if (r < 0.03) next = now + 1e6;                  // far future: overflow
    else if (r < 0.04) next = now + std::ldexp(1.0, -40);  // the same bucket, by round-off
    q.set(top, next);
    ASSERT_TRUE(q.same(k++)) << "seed " << seed << ", step " << step;
    // A partner's event changes: anywhere at or after now (earlier, later, across
    // buckets), sometimes to exactly another particle's time (a tie broken by index).
    const int p = pick(rng);
    const double s = u(rng);
    double v = now + scale * 3 * u(rng);
    if (s < 0.05) v = q.ref.time(pick(rng)) < kInf ? std::max(now, q.ref.time(pick(rng))) : now;
    else if (s < 0.08) v = kInf;
    else if (s < 0.10) v = now;
    q.set(p, v);
    ASSERT_TRUE(q.same(k++)) << "seed " << seed << ", step " << step;
  }
  // Years ended and an oversized bucket after the rate change forced rebuilds.
  EXPECT_GT(q.cal.rebuilds(), 3);
}

TEST(EventQueue, CalendarAdversarialTimes) {
  const int n = 64;
  QueueTrio q(n);
  long k = 0;
  // All at one finite time (no width can be derived): ties broken by index only.
  for (int i = n - 1; i >= 0; --i, ++k) {
    q.set(i, 1.0);
    ASSERT_TRUE(q.same(k));
  }
  for (int i = 0; i < n; ++i, ++k) {
    q.set(q.ref.top(), 1.0);  // the same time again
    ASSERT_TRUE(q.same(k));
  }
  // Spread out, then every particle to +inf (back to heap-only) and back to finite.
  for (int i = 0; i < n; ++i, ++k) {
    q.set(i, 1.0 + i * 0.01);
    ASSERT_TRUE(q.same(k));
  }
  for (int i = 0; i < n; ++i, ++k) {
    q.set(q.ref.top(), 2.0 + i * 0.01);
    ASSERT_TRUE(q.same(k));
  }
  for (int i = 0; i < n; ++i, ++k) {
    q.set(i, kInf);
    ASSERT_TRUE(q.same(k));
  }
  for (int i = 0; i < 3 * n; ++i, ++k) {
    q.set((i * 7) % n, i % 5 == 0 ? 1e300 : 3.0 + (i % 11) * 1e-3);
    ASSERT_TRUE(q.same(k));
  }
  // Far-future events and times an ulp apart, across the end of the year.
  for (int step = 0; step < 20000; ++step, ++k) {
    const int top = q.ref.top();
    const double now = q.ref.top_time();
    const double next = step % 17 == 0 ? now * 4 : step % 5 == 0 ? std::nextafter(now, kInf) : now + 1e-3 * (step % 7);
    q.set(top, next);
    ASSERT_TRUE(q.same(k)) << "step " << step;
    q.set((step * 13) % n, step % 3 ? std::nextafter(now, kInf) : now + 0.5);
    ASSERT_TRUE(q.same(k)) << "step " << step;
  }
}

struct Recorded {
  std::vector<std::pair<int, int>> pairs;
  std::vector<double> times;
};

Recorded record(Simulation& sim, int collisions) {
  Recorded r;
  sim.on_collision = [&](const CollisionRecord& c) {
    // A pair is recorded unordered: which of the two entries comes due first is a
    // round-off tie.
    r.pairs.emplace_back(c.j >= 0 ? std::min(c.i, c.j) : c.i, c.j >= 0 ? std::max(c.i, c.j) : c.j);
    r.times.push_back(c.t);
  };
  while (static_cast<int>(r.times.size()) < collisions) sim.step();
  return r;
}

// The same fluid driven through `kind` and through the linear scan: the same predictions
// and the same total order of events, so identical to the bit.
void expect_bit_identical_to_linear_scan(QueueKind kind) {
  const ContactLaw law{0.9, 0.5, 0.2};
  auto a = testing::make_fluid(300, 0.25, test::test_seed(22), false, law, kind, NeighborSearch::kCells, 9.81);
  auto b = testing::make_fluid(300, 0.25, test::test_seed(22), false, law, QueueKind::kLinear,
                               NeighborSearch::kCells, 9.81);
  const auto ra = record(a, 20000), rb = record(b, 20000);
  EXPECT_EQ(ra.pairs, rb.pairs);
  EXPECT_EQ(ra.times, rb.times);
}

TEST(EventQueue, SimulationWithHeapIsBitIdenticalToLinearScan) { expect_bit_identical_to_linear_scan(QueueKind::kHeap); }

TEST(EventQueue, SimulationWithCalendarIsBitIdenticalToLinearScan) {
  expect_bit_identical_to_linear_scan(QueueKind::kCalendar);
}

TEST(NeighborSearch, CellsMatchBruteForce) {
  const ContactLaw law{0.9, 0.5, 0.2};
  auto a = testing::make_fluid(300, 0.25, test::test_seed(23), false, law, QueueKind::kHeap,
                               NeighborSearch::kCells, 9.81);
  auto b = testing::make_fluid(300, 0.25, test::test_seed(23), false, law, QueueKind::kHeap,
                               NeighborSearch::kAllPairs, 9.81);
  const int n = 600;  // ~2 collisions per particle
  const auto ra = record(a, n), rb = record(b, n);
  // Cell crossings re-predict at other instants, so event times differ by round-off
  // (~1e-16 relative), which the chaotic dynamics amplify by a factor of ~10 per
  // collision and particle (at seed 23 the partner sequences part after ~950
  // collisions, ~3 per particle). Over the first 600 the partners must agree and
  // the times to 1e-9 relative.
  std::size_t first = 0;
  while (first < ra.pairs.size() && ra.pairs[first] == rb.pairs[first]) ++first;
  std::printf("cells vs brute force: identical partners for the first %zu collisions\n", first);
  for (std::size_t k = first; k < std::min(first + 4, ra.pairs.size()); ++k)
    std::printf("  %zu: cells (%d,%d) t=%.17g   brute (%d,%d) t=%.17g\n", k, ra.pairs[k].first, ra.pairs[k].second,
                ra.times[k], rb.pairs[k].first, rb.pairs[k].second, rb.times[k]);
  ASSERT_EQ(ra.pairs, rb.pairs);
  for (int k = 0; k < n; ++k)
    ASSERT_NEAR(ra.times[static_cast<std::size_t>(k)], rb.times[static_cast<std::size_t>(k)],
                1e-9 * rb.times[static_cast<std::size_t>(k)]);
}


// A cell over its initial capacity (3 places in its record, session 8, beyond which
// it spills into a block of 64; 7 places in the fourth pass, 8 before the count moved into the
// record, issue 14 fourth pass) must grow without losing anyone. A
// walled box 3.99 d wide has cells 1.33 d wide (1.198 d in z, whose grid reaches a
// diameter beyond base and lid); 9 spheres, a cube's corners and its centre (cube
// side 1.16 d: centre to corner 1.0046 d), fit in the middle cell. Cells must then
// give the brute-force search's collisions, as in CellsMatchBruteForce (same
// partners, times to 1e-9 relative: the two searches re-predict at different
// instants, so round-off parts them only after many collisions).
TEST(NeighborSearch, CellOverCapacityGrowsAndMatchesBruteForce) {
  auto build = [](NeighborSearch search) {
    SystemConfig c;
    c.diameter_m = 1e-3;
    c.length_m = c.depth_m = c.height_m = 3.99e-3;
    c.gravity_m_s2 = 0.0;
    c.search = search;
    Simulation sim(c);
    std::mt19937_64 rng(test::test_seed(24));
    std::normal_distribution<double> g(0.0, 1.0);
    const double s = 1.16e-3, x0 = 1.995e-3 - 0.5 * s;
    auto add = [&](double x, double y, double z) { sim.add_particle({x, y, z}, {g(rng), g(rng), g(rng)}, {}, 0); };
    for (int k = 0; k < 8; ++k) add(x0 + s * (k & 1), x0 + s * ((k >> 1) & 1), x0 + s * ((k >> 2) & 1));
    add(x0 + 0.5 * s, x0 + 0.5 * s, x0 + 0.5 * s);
    sim.start(0.0);
    return sim;
  };
  Simulation a = build(NeighborSearch::kCells), b = build(NeighborSearch::kAllPairs);
  ASSERT_EQ(a.cell_counts(), (std::array<int, 3>{3, 3, 5}));
  const int n = 300;
  const auto ra = record(a, n), rb = record(b, n);
  ASSERT_EQ(ra.pairs, rb.pairs);
  for (int k = 0; k < n; ++k)
    ASSERT_NEAR(ra.times[static_cast<std::size_t>(k)], rb.times[static_cast<std::size_t>(k)],
                1e-9 * rb.times[static_cast<std::size_t>(k)]);
  EXPECT_EQ(a.check_state(a.time(), 1e-9 * a.config().diameter_m).overlapping_pairs, 0);
}

// Session 8: a cell keeps three places in its record and spills into a block beyond;
// the block returns when the count falls back to three. A walled column 1.99 d wide
// and 7.99 d high (one cell across, 9 cells of 1.11 d in z, the z grid reaching a
// diameter beyond base and lid) holding 14 spheres (two per layer to start), under
// gravity with speeds of ~0.1 m/s (against sqrt(g H) = 0.28 m/s), so that they crowd
// the lower cells, re-sorted every 97 events (resort() rebuilds every record,
// spilled ones too), run for 2 * 10^4 events: cells of four or more centres (counted
// from the positions every 100 events: 33 of the 200 samples at the default seed;
// the test asserts some) come and go. A member lost by a spill or its return would
// miss its collisions and overlap a neighbour, which the brute-force state checker
// sees; elastic smooth spheres conserve kinetic plus potential energy to round-off
// (1e-9 relative: ~10^4 collisions adding ~1e-16 each, with ample room).
TEST(NeighborSearch, CellSpillsKeepEveryMember) {
  SystemConfig c;
  c.diameter_m = 1e-3;
  c.length_m = c.depth_m = 1.99e-3;
  c.height_m = 7.99e-3;
  c.gravity_m_s2 = 9.81;
  c.resort_every_events = 97;
  Simulation sim(c);
  std::mt19937_64 rng(test::test_seed(25));
  std::normal_distribution<double> g(0.0, 1.0);
  for (int k = 0; k < 14; ++k) {
    const double a = 0.5e-3 + 0.99e-3 * (k % 2), b = (k / 2) % 2 ? 1.99e-3 - a : a;
    sim.add_particle({a, b, 0.55e-3 + 1.05e-3 * (k / 2)},
                     {0.1 * g(rng), 0.1 * g(rng), 0.1 * g(rng)}, {}, 0);
  }
  sim.start(0.0);
  auto energy = [&] { return testing::kinetic_energy(sim, sim.time()) + testing::potential_energy(sim, sim.time()); };
  const double e0 = energy();
  int spilled = 0;  // samples with some cell holding >= 4 centres
  for (int chunk = 0; chunk < 200; ++chunk) {
    sim.run_until(kInf, 100);
    std::array<int, 9> occ{};  // the z cells
    for (int i = 0; i < sim.size(); ++i) {
      const Vec3 r = sim.position(i, sim.time());
      const int cz = std::clamp(static_cast<int>((r.z + c.diameter_m) / ((c.height_m + 2 * c.diameter_m) / 9)), 0, 8);
      ++occ[static_cast<std::size_t>(cz)];
    }
    spilled += *std::max_element(occ.begin(), occ.end()) >= 4;
  }
  std::printf("samples with a cell of >= 4 centres: %d of 200\n", spilled);
  EXPECT_GT(spilled, 0);
  EXPECT_EQ(sim.stats().events, 20000);
  EXPECT_GT(sim.stats().pair_collisions, 1000);
  const StateCheck s = sim.check_state(sim.time(), 1e-9 * c.diameter_m);
  EXPECT_EQ(s.overlapping_pairs, 0);
  EXPECT_EQ(s.wall_violations, 0);
  EXPECT_NEAR(energy(), e0, 1e-9 * e0);
}
}  // namespace
}  // namespace shakelab::sim
