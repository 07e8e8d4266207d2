#include "shakelab/sim/fluid.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace shakelab::sim {

Simulation make_fluid(const FluidOptions& o) {
  SystemConfig c;
  c.diameter_m = 1e-3;
  const double side = std::cbrt(o.n * kPi * 1e-9 / 6.0 / o.packing_fraction);
  c.length_m = c.depth_m = c.height_m = side;
  c.periodic = {o.periodic, o.periodic, o.periodic};
  c.gravity_m_s2 = o.gravity_m_s2;
  c.mass_kg = {1e-6, 1e-6};
  c.pair_law = {o.law, o.law, o.law};
  c.wall_law = o.law;
  c.queue = o.queue;
  c.search = o.search;
  c.resort_every_events = o.resort_every_events;
  Simulation sim(c);
  const int m = static_cast<int>(std::ceil(std::cbrt(static_cast<double>(o.n)) - 1e-9));
  // Periodic: sites fill the box evenly; walled: centres stay one radius (+1 um) inside.
  const double a = (o.periodic ? side : side - 1e-3 - 2e-6) / (o.periodic ? m : std::max(m - 1, 1));
  const double first = o.periodic ? 0.5 * a : 0.5e-3 + 1e-6;
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Vec3> v(static_cast<std::size_t>(o.n));
  Vec3 mean;
  for (auto& x : v) {
    x = {g(rng), g(rng), g(rng)};
    mean += (1.0 / o.n) * x;
  }
  std::vector<Vec3> sites;
  for (int iz = 0; iz < m; ++iz)
    for (int iy = 0; iy < m; ++iy)
      for (int ix = 0; ix < m; ++ix) sites.push_back({first + ix * a, first + iy * a, first + iz * a});
  sites.resize(static_cast<std::size_t>(o.n));
  if (o.shuffled) std::shuffle(sites.begin(), sites.end(), rng);
  for (int k = 0; k < o.n; ++k)
    sim.add_particle(sites[static_cast<std::size_t>(k)], v[static_cast<std::size_t>(k)] - mean, {}, k % 2);
  sim.start(0.0);
  return sim;
}

}  // namespace shakelab::sim
