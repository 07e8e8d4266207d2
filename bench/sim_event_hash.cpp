// Fixed-work driver for the event-driven core (docs/benchmarks.md, "Event-driven
// core, third pass"): the elastic fluid of sim_bench (phi = 0.3, periodic), 20 N
// events of warm-up, then exactly EVENTS events; prints CPU ns per event and a hash
// of the complete final state (every particle's r, v, w, t, counter, last collision
// time and pending event, the time and the statistics), so that two builds can be
// checked to process the same event sequence to the bit.
//   build/release/bench/sim_event_hash N EVENTS [shuffled 0|1 [RESORT_EVERY [QUEUE]]]
// (RESORT_EVERY: SystemConfig::resort_every_events, -1 = automatic, the default;
// 0 = never. QUEUE: calendar (the default) or heap. The hash depends on neither.)
// or, for the study's three cases of sim_bench (rough, inelastic, TC model, vibrated;
// fill and settle, then PERIODS drive periods):
//   build/release/bench/sim_event_hash wave_gas|leidenfrost|convection PERIODS
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>

#include "shakelab/sim/fluid.hpp"
#include "shakelab/sim/scene.hpp"
#include "study_cases.hpp"

namespace {
using namespace shakelab::sim;

double cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// FNV-1a over the bytes of each field (no padding bytes are hashed).
struct Hash {
  std::uint64_t h = 1469598103934665603ULL;
  template <class T>
  void add(const T& v) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    for (unsigned char c : b) {
      h ^= c;
      h *= 1099511628211ULL;
    }
  }
};

void hash_state(Hash& h, const Simulation::State& s) {
  for (const auto& p : s.particles) {
    h.add(p.r.x), h.add(p.r.y), h.add(p.r.z), h.add(p.v.x), h.add(p.v.y), h.add(p.v.z);
    h.add(p.w.x), h.add(p.w.y), h.add(p.w.z), h.add(p.t), h.add(p.count), h.add(p.t_coll);
  }
  for (const auto& e : s.events) h.add(e.t), h.add(e.partner), h.add(e.partner_count);
  h.add(s.now), h.add(s.stats.events), h.add(s.stats.pair_collisions), h.add(s.stats.stale);
  h.add(s.stats.tc_collisions), h.add(s.stats.pair_virial_J), h.add(s.stats.pair_loss_J), h.add(s.stats.wall_loss_J);
}

// The scenes of sim_bench's BM_StudyCase.
int study(const std::string& which, int periods) {
  if (periods < 1) {
    std::fprintf(stderr, "PERIODS = %d: expected a positive number of drive periods\n", periods);
    return 2;
  }
  const Scene sc = bench::study_scene(which);
  const FillResult fill = fill_and_settle(sc);
  Simulation sim(sc.system());
  for (const auto& p : fill.particles) sim.add_particle(p.r, p.v, p.w, p.species);
  sim.start(0.0);
  const double t0 = cpu_s();
  sim.run_until(periods / sc.shake_hz());
  const double dt = cpu_s() - t0;
  Hash h;
  hash_state(h, sim.state());
  std::printf("%s periods=%d events=%lld ns/event=%.0f hash=%016llx\n", which.c_str(), periods,
              static_cast<long long>(sim.stats().events), 1e9 * dt / static_cast<double>(sim.stats().events),
              static_cast<unsigned long long>(h.h));
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s N EVENTS [shuffled 0|1 [RESORT_EVERY [calendar|heap]]]\n", argv[0]);
    return 2;
  }
  const std::string which = argv[1];
  if (which == "wave_gas" || which == "leidenfrost" || which == "convection") return study(which, std::atoi(argv[2]));
  FluidOptions o;
  o.n = std::atoi(argv[1]);
  o.packing_fraction = 0.3;
  const long long events = std::atoll(argv[2]);
  o.shuffled = argc > 3 && std::atoi(argv[3]) != 0;
  if (argc > 4) o.resort_every_events = std::atoll(argv[4]);
  if (argc > 5) {
    const std::string q = argv[5];
    if (q == "heap") o.queue = QueueKind::kHeap;
    else if (q != "calendar") {
      std::fprintf(stderr, "QUEUE = %s: expected calendar or heap\n", argv[5]);
      return 2;
    }
  }
  if (o.n < 8 || events < 1) {
    std::fprintf(stderr, "N = %s, EVENTS = %s: expected N >= 8 and EVENTS >= 1\n", argv[1], argv[2]);
    return 2;
  }
  Simulation sim = make_fluid(o);
  sim.run_until(kInf, 20LL * o.n);
  const auto e0 = sim.stats().events, c0 = sim.stats().pair_collisions;
  const double t0 = cpu_s();
  sim.run_until(kInf, events);
  const double dt = cpu_s() - t0;
  const Simulation::State s = sim.state();
  Hash h;
  hash_state(h, s);
  const double ev = static_cast<double>(sim.stats().events - e0);
  const double co = static_cast<double>(sim.stats().pair_collisions - c0);
  std::printf("N=%d events=%.0f ns/event=%.0f collisions/s=%.3fM events/s=%.3fM hash=%016llx\n", o.n, ev,
              1e9 * dt / ev, co / dt / 1e6, ev / dt / 1e6, static_cast<unsigned long long>(h.h));
  return 0;
}
