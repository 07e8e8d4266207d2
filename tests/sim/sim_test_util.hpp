#pragma once
// Helpers shared by the libsim tests.
#include "shakelab/sim/sim.hpp"

namespace shakelab::sim::testing {

inline Simulation make_fluid(int n, double phi, std::uint64_t seed, bool periodic, ContactLaw law = {},
                             QueueKind queue = QueueKind::kHeap, NeighborSearch search = NeighborSearch::kCells,
                             double gravity = 0.0) {
  FluidOptions o;
  o.n = n;
  o.packing_fraction = phi;
  o.seed = seed;
  o.periodic = periodic;
  o.law = law;
  o.queue = queue;
  o.search = search;
  o.gravity_m_s2 = gravity;
  return sim::make_fluid(o);
}

// Translational plus rotational kinetic energy at time t (J).
inline double kinetic_energy(const Simulation& s, double t) {
  double e = 0;
  for (int i = 0; i < s.size(); ++i) {
    e += 0.5 * s.mass(i) * norm2(s.velocity(i, t));
    e += 0.5 * s.config().inertia_factor * s.mass(i) * s.radius() * s.radius() * norm2(s.angular_velocity(i));
  }
  return e;
}

inline double potential_energy(const Simulation& s, double t) {
  double e = 0;
  for (int i = 0; i < s.size(); ++i) e += s.mass(i) * s.config().gravity_m_s2 * s.position(i, t).z;
  return e;
}

}  // namespace shakelab::sim::testing
