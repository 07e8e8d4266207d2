// The spatial re-sort of particles in memory (issue 14) changes nothing a run
// produces: the same events in the same order, the same state by particle id, the
// same checkpoint, the same resume, whatever the re-sort interval.
#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "shakelab/sim/sim.hpp"
#include "shakelab/vision/error.hpp"
#include "test_support.hpp"

namespace shakelab::sim {
namespace {

std::int64_t scaled(double n) { return static_cast<std::int64_t>(n * test::test_scale()); }

// Bitwise equality of doubles (EXPECT_EQ on doubles would let -0 == +0 pass, and
// NaN would fail): a re-sort must not change a single bit.
std::uint64_t bits(double x) { return std::bit_cast<std::uint64_t>(x); }

// Every collision as seen by the observer, in order.
struct Trace {
  std::vector<double> t;
  std::vector<int> i, j;
  std::vector<double> impulse_x;
};

void expect_same_state(const Simulation::State& a, const Simulation::State& b, const char* what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(bits(a.now), bits(b.now));
  ASSERT_EQ(a.particles.size(), b.particles.size());
  ASSERT_EQ(a.events.size(), b.events.size());
  ASSERT_EQ(a.crossings.size(), b.crossings.size());
  int bad = 0;
  for (std::size_t i = 0; i < a.particles.size(); ++i) {
    const Particle &p = a.particles[i], &q = b.particles[i];
    for (int k = 0; k < 3; ++k) {
      bad += bits(p.r[k]) != bits(q.r[k]);
      bad += bits(p.v[k]) != bits(q.v[k]);
      bad += bits(p.w[k]) != bits(q.w[k]);
      bad += p.cell[static_cast<std::size_t>(k)] != q.cell[static_cast<std::size_t>(k)];
    }
    bad += bits(p.t) != bits(q.t);
    bad += bits(p.t_coll) != bits(q.t_coll);
    bad += p.count != q.count;
    bad += p.species != q.species;
    for (const auto* ev : {&a.events, &a.crossings}) {
      const Event& e = (*ev)[i];
      const Event& f = (ev == &a.events ? b.events : b.crossings)[i];
      bad += bits(e.t) != bits(f.t);
      bad += e.kind != f.kind;
      bad += e.partner != f.partner;
      bad += e.partner_count != f.partner_count;
    }
  }
  EXPECT_EQ(bad, 0) << "fields differing between the two states";
  EXPECT_EQ(a.stats.events, b.stats.events);
  EXPECT_EQ(a.stats.pair_collisions, b.stats.pair_collisions);
  EXPECT_EQ(a.stats.wall_collisions, b.stats.wall_collisions);
  EXPECT_EQ(a.stats.base_collisions, b.stats.base_collisions);
  EXPECT_EQ(a.stats.tc_collisions, b.stats.tc_collisions);
  EXPECT_EQ(a.stats.cell_crossings, b.stats.cell_crossings);
  EXPECT_EQ(a.stats.stale, b.stats.stale);
  EXPECT_EQ(a.stats.segment_events, b.stats.segment_events);
  EXPECT_EQ(bits(a.stats.pair_virial_J), bits(b.stats.pair_virial_J));
  EXPECT_EQ(bits(a.stats.base_work_J), bits(b.stats.base_work_J));
  EXPECT_EQ(bits(a.stats.wall_loss_J), bits(b.stats.wall_loss_J));
  EXPECT_EQ(bits(a.stats.pair_loss_J), bits(b.stats.pair_loss_J));
}

void expect_same_trace(const Trace& a, const Trace& b) {
  ASSERT_EQ(a.t.size(), b.t.size());
  std::size_t first_bad = a.t.size();
  for (std::size_t k = 0; k < a.t.size() && first_bad == a.t.size(); ++k)
    if (bits(a.t[k]) != bits(b.t[k]) || a.i[k] != b.i[k] || a.j[k] != b.j[k] ||
        bits(a.impulse_x[k]) != bits(b.impulse_x[k]))
      first_bad = k;
  EXPECT_EQ(first_bad, a.t.size()) << "collision sequences differ from collision " << first_bad;
}

// The slots really are in cell order after a re-sort (otherwise the identity tests
// below would pass without testing anything): walking the slots, the particles'
// cell indices never decrease, except around the one particle the last event (after
// the last re-sort, with interval 1) may have moved into another cell: at most two
// descents. And the permutation is not the identity.
void expect_cell_order(const Simulation& sim) {
  const auto nc = sim.cell_counts();
  std::vector<std::int64_t> cell_at(static_cast<std::size_t>(sim.size()), -1);
  for (int i = 0; i < sim.size(); ++i) {
    const auto& c = sim.particle(i).cell;
    cell_at[static_cast<std::size_t>(sim.memory_slot(i))] = c[0] + nc[0] * (c[1] + static_cast<std::int64_t>(nc[1]) * c[2]);
  }
  int descents = 0, moved = 0;
  for (std::size_t k = 0; k + 1 < cell_at.size(); ++k) descents += cell_at[k + 1] < cell_at[k];
  for (int i = 0; i < sim.size(); ++i) moved += sim.memory_slot(i) != i;
  EXPECT_LE(descents, 2);
  EXPECT_GT(moved, sim.size() / 2) << "the re-sort left most particles in creation order";
}

TEST(Resort, FluidRunIsBitIdenticalForAnyResortInterval) {
  // Elastic smooth spheres, periodic, phi = 0.3 (the benchmark's fluid), from the
  // lattice: intervals 1 (re-sort before every event), 7, automatic and never.
  const std::int64_t events = scaled(1.5e5);
  auto run = [&](std::int64_t every, Trace* trace, bool check_order) {
    FluidOptions o;
    o.n = 1000;
    o.packing_fraction = 0.3;
    o.seed = test::test_seed(41);
    o.resort_every_events = every;
    Simulation sim = make_fluid(o);
    if (trace)
      sim.on_collision = [trace](const CollisionRecord& c) {
        trace->t.push_back(c.t);
        trace->i.push_back(c.i);
        trace->j.push_back(c.j);
        trace->impulse_x.push_back(c.outcome.impulse.x);
      };
    sim.run_until(kInf, events);
    if (check_order) expect_cell_order(sim);
    return sim.state();
  };
  Trace never_trace, every_trace;
  const auto never = run(0, &never_trace, false);
  const auto every = run(1, &every_trace, true);
  const auto seven = run(7, nullptr, false);
  const auto automatic = run(-1, nullptr, false);
  std::printf("fluid: %lld events, %lld pair collisions, %lld crossings\n",
              static_cast<long long>(never.stats.events), static_cast<long long>(never.stats.pair_collisions),
              static_cast<long long>(never.stats.cell_crossings));
  EXPECT_EQ(never.stats.events, events);
  expect_same_trace(never_trace, every_trace);
  expect_same_state(never, every, "interval 1 vs never");
  expect_same_state(never, seven, "interval 7 vs never");
  expect_same_state(never, automatic, "automatic vs never");
}

Scene rough_bed() {
  // The full model: rough inelastic spheres of two species, TC model, resting
  // contacts, vibrated bi-parabolic base and a lid, side walls.
  Scene s;
  s.length_d = 40;
  s.glass_layers = 1.5;
  s.steel_layers = 1.5;
  s.gamma = 9;
  s.settle_s = 0.02;
  return s;
}

Simulation::State run_bed(const Scene& s, const FillResult& fill, std::int64_t every, double t_end,
                          const Simulation::State* resume_from, double t_resume, Trace* trace) {
  SystemConfig cfg = s.system();
  cfg.resort_every_events = every;
  Simulation sim(cfg);
  if (resume_from) {
    sim.set_state(*resume_from);
  } else {
    for (const auto& p : fill.particles) sim.add_particle(p.r, p.v, p.w, p.species);
    sim.start(0.0);
  }
  if (trace)
    sim.on_collision = [trace](const CollisionRecord& c) {
      trace->t.push_back(c.t);
      trace->i.push_back(c.i);
      trace->j.push_back(c.j);
      trace->impulse_x.push_back(c.outcome.impulse.x);
    };
  if (!resume_from && t_resume > 0) {
    sim.run_until(t_resume);
    return sim.state();
  }
  sim.run_until(t_end);
  if (every == 1) expect_cell_order(sim);
  return sim.state();
}

TEST(Resort, ShakenRoughBedIsBitIdenticalAndResumesIdentically) {
  const Scene s = rough_bed();
  const FillResult fill = fill_and_settle(s);
  const double period = 1.0 / s.shake_hz();
  const double t_end = (test::test_scale() < 1 ? 1.0 : 2.0) * period;
  Trace never_trace, every_trace;
  const auto never = run_bed(s, fill, 0, t_end, nullptr, 0, &never_trace);
  const auto every = run_bed(s, fill, 1, t_end, nullptr, 0, &every_trace);
  const auto automatic = run_bed(s, fill, -1, t_end, nullptr, 0, nullptr);
  std::printf("bed: %zu spheres, %lld events, %lld pair and %lld wall collisions (%lld TC)\n",
              never.particles.size(), static_cast<long long>(never.stats.events),
              static_cast<long long>(never.stats.pair_collisions), static_cast<long long>(never.stats.wall_collisions),
              static_cast<long long>(never.stats.tc_collisions));
  EXPECT_GT(never.stats.pair_collisions, 0);
  EXPECT_GT(never.stats.tc_collisions, 0);
  expect_same_trace(never_trace, every_trace);
  expect_same_state(never, every, "interval 1 vs never");
  expect_same_state(never, automatic, "automatic vs never");
  // Checkpoint half-way in a run that re-sorts often, resume in one that never does
  // (and the other way round): the state to resume from is the same (it is by id),
  // and so is the end.
  const auto half_every = run_bed(s, fill, 3, t_end, nullptr, 0.5 * t_end, nullptr);
  const auto half_never = run_bed(s, fill, 0, t_end, nullptr, 0.5 * t_end, nullptr);
  expect_same_state(half_never, half_every, "checkpoints at half time");
  const auto resumed_never = run_bed(s, fill, 0, t_end, &half_every, 0, nullptr);
  const auto resumed_every = run_bed(s, fill, 1, t_end, &half_never, 0, nullptr);
  expect_same_state(never, resumed_never, "resumed without re-sorting");
  expect_same_state(never, resumed_every, "resumed re-sorting every event");
}

TEST(Resort, NegativeIntervalBelowMinusOneIsRefused) {
  SystemConfig c;
  c.resort_every_events = -2;
  try {
    c.validate();
    FAIL() << "resort_every_events = -2 accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("resort_every_events = -2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace shakelab::sim
