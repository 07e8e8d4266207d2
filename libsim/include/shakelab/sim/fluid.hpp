#pragma once
// Bulk hard-sphere fluids for tests and benchmarks: N spheres of diameter 1 mm and
// mass 1 mg at a given packing fraction in a cubic box (periodic or walled), on a
// simple-cubic lattice with Gaussian velocities (unit variance per component, m/s)
// and zero total momentum. The lattice melts within a few collisions per particle.
#include <cstdint>

#include "shakelab/sim/simulation.hpp"

namespace shakelab::sim {

struct FluidOptions {
  int n = 4000;
  double packing_fraction = 0.3;  // must leave lattice spacing > d (phi < 0.52)
  bool periodic = true;
  ContactLaw law{};               // pairs and walls; default elastic and smooth
  double gravity_m_s2 = 0.0;
  QueueKind queue = QueueKind::kCalendar;
  NeighborSearch search = NeighborSearch::kCells;
  std::int64_t resort_every_events = -1;  // SystemConfig::resort_every_events
  // Add the particles in a random order instead of lattice order: memory then holds
  // them as a long run mixes them (benchmarks of the re-sort; the physics is the same).
  bool shuffled = false;
  std::uint64_t seed = 1;
};

Simulation make_fluid(const FluidOptions& o);

}  // namespace shakelab::sim
