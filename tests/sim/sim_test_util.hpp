#pragma once
// Builders shared by the libsim tests: elastic or inelastic hard-sphere fluids on
// a lattice with Maxwellian velocities, and small shaken beds.
#include <cmath>
#include <random>

#include "shakelab/sim/sim.hpp"

namespace shakelab::sim::testing {

// N spheres of diameter 1 mm at packing fraction phi in a cubic box, periodic or
// walled, no gravity; simple-cubic lattice, Gaussian velocities of unit variance
// per component (m/s), zero total momentum.
inline Simulation make_fluid(int n, double phi, std::uint64_t seed, bool periodic, ContactLaw law = {},
                             QueueKind queue = QueueKind::kHeap, NeighborSearch search = NeighborSearch::kCells,
                             double gravity = 0.0) {
  SystemConfig c;
  c.diameter_m = 1e-3;
  const double side = std::cbrt(n * kPi * 1e-9 / 6.0 / phi);
  c.length_m = c.depth_m = c.height_m = side;
  c.periodic = {periodic, periodic, periodic};
  c.gravity_m_s2 = gravity;
  c.mass_kg = {1e-6, 1e-6};
  c.pair_law = {law, law, law};
  c.wall_law = law;
  c.queue = queue;
  c.search = search;
  Simulation sim(c);
  const int m = static_cast<int>(std::ceil(std::cbrt(static_cast<double>(n)) - 1e-9));
  const double a = (periodic ? side : side - 1e-3) / m;
  const double o = periodic ? 0.5 * a : 0.5e-3 + 0.5 * a - 0.5 * a;  // walls: first site at r
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Vec3> v(static_cast<std::size_t>(n));
  Vec3 mean;
  for (auto& x : v) {
    x = {g(rng), g(rng), g(rng)};
    mean += (1.0 / n) * x;
  }
  int k = 0;
  for (int iz = 0; iz < m && k < n; ++iz)
    for (int iy = 0; iy < m && k < n; ++iy)
      for (int ix = 0; ix < m && k < n; ++ix, ++k) {
        const Vec3 r = periodic ? Vec3{o + ix * a, o + iy * a, o + iz * a}
                                : Vec3{0.5e-3 + ix * a + 0.5 * (a - 1e-3) * 0 + 1e-6, 0.5e-3 + iy * a + 1e-6,
                                       0.5e-3 + iz * a + 1e-6};
        sim.add_particle(r, v[static_cast<std::size_t>(k)] - mean, {}, k % 2);
      }
  sim.start(0.0);
  return sim;
}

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
