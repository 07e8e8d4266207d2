// A single ball on the vibrating base, against an independent computation of the
// same motion (marching + bisection on the gap, no quadratic roots), and a ball
// that comes to rest on the base.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "shakelab/sim/sim.hpp"
#include "test_support.hpp"

namespace shakelab::sim {
namespace {

SystemConfig ball_box(double gamma, double e, double tc) {
  SystemConfig c;
  c.diameter_m = 1e-3;
  c.length_m = c.depth_m = 3e-3;
  c.height_m = 0.2;
  c.drive.amplitude_m = 1e-3;
  c.drive.shake_hz = std::sqrt(gamma * 9.81 / (4 * kPi * kPi * 1e-3));
  c.wall_law = {e, -1.0, 0.0};
  c.tc_s = tc;
  return c;
}

// Independent reference: the bi-parabola written from its definition in phase u.
struct Reference {
  double A, f, g = 9.81, R = 0.5e-3, e;
  double zb(double t) const {
    const double u = t * f - std::floor(t * f);
    return u < 0.5 ? 16 * A * u * (0.5 - u) : -16 * A * (u - 0.5) * (1 - u);
  }
  double vb(double t) const {
    const double u = t * f - std::floor(t * f);
    return u < 0.5 ? 16 * A * f * (0.5 - 2 * u) : -16 * A * f * (1.5 - 2 * u);
  }
  // Next bounce after leaving the base at time t0 with height z and speed v.
  double next_bounce(double t0, double z, double v) const {
    auto gap = [&](double t) { return z + v * (t - t0) - 0.5 * g * (t - t0) * (t - t0) - R - zb(t); };
    const double dt = 1e-5 / f;
    double a = t0 + 1e-3 * dt, b = a + dt;
    while (gap(b) > 0) { a = b; b += dt; }
    for (int it = 0; it < 200; ++it) {
      const double m = 0.5 * (a + b);
      if (m <= a || m >= b) break;
      (gap(m) > 0 ? a : b) = m;
    }
    return 0.5 * (a + b);
  }
};

TEST(Ball, BounceTimesMatchIndependentComputation) {
  const double gamma = 4.0, e = 0.8;
  const SystemConfig c = ball_box(gamma, e, 0.0);
  Simulation sim(c);
  sim.add_particle({1.5e-3, 1.5e-3, 5e-3}, {}, {}, 0);
  struct Bounce { double t, z, v; };
  std::vector<Bounce> bounces;
  sim.on_collision = [&](const CollisionRecord& r) {
    if (r.j == -1 - kBase) bounces.push_back({r.t, sim.particle(0).r.z, sim.particle(0).v.z});
  };
  sim.start(0.0);
  const int n = 200;
  while (static_cast<int>(bounces.size()) < n) sim.step();
  const Reference ref{c.drive.amplitude_m, c.drive.shake_hz, 9.81, 0.5e-3, e};
  // Each flight is recomputed independently from the state the simulator left the
  // base with, so chaotic growth of round-off between flights does not enter.
  double worst = std::abs(ref.next_bounce(0.0, 5e-3, 0.0) - bounces[0].t);
  for (int k = 1; k < n; ++k) {
    const Bounce& b = bounces[static_cast<std::size_t>(k - 1)];
    worst = std::max(worst, std::abs(ref.next_bounce(b.t, b.z, b.v) - bounces[static_cast<std::size_t>(k)].t));
  }
  std::printf("%d bounces up to t = %.4f s (%.1f periods); largest difference %.3g s\n", n, bounces.back().t,
              bounces.back().t * c.drive.shake_hz, worst);
  // Both compute the same flight to round-off: the simulator by the quadratic root
  // in local segment time, the reference by bisection in the global phase t f -
  // floor(t f), which at t ~ 20 s (700 periods) resolves only ~1e-14 s; slow
  // (grazing) impacts amplify the gap's round-off by 1/impact speed. Observed:
  // 1.6e-12 s. 1e-11 s is still ten orders below a period.
  EXPECT_LT(worst, 1e-11);
}

TEST(Ball, ComesToRestWithoutSinkingOrStalling) {
  // Gamma = 0.5 < 1: the ball never leaves the base once it has settled. With the
  // TC model (tc = 1e-5 s) its bounces stop shrinking below tc: the run must reach
  // t = 2 s with a bounded number of events and the ball never below the base.
  const SystemConfig c = ball_box(0.5, 0.5, 1e-5);
  Simulation sim(c);
  sim.add_particle({1.5e-3, 1.5e-3, 3e-3}, {}, {}, 0);
  sim.start(0.0);
  double lowest = kInf;
  for (int k = 1; k <= 2000; ++k) {
    const double t = 1e-3 * k;
    // At most ~1/tc bounces per second: 1e6 events per 1 ms would be a stall.
    ASSERT_TRUE(sim.run_until(t, 1000000)) << "stalled before t = " << t;
    lowest = std::min(lowest, sim.position(0, t).z - 0.5e-3 - sim.box_z(t));
    // 1e-12 m: round-off in the gap of two parabolas of size ~1e-3 m is ~1e-19 m.
    ASSERT_GT(sim.position(0, t).z - 0.5e-3 - sim.box_z(t), -1e-12) << "ball sank at t = " << t;
  }
  const double gap = sim.position(0, 2.0).z - 0.5e-3 - sim.box_z(2.0);
  std::printf("ball at rest: %lld events in 2 s, TC %lld, final gap %.3g m, lowest %.3g m\n",
              static_cast<long long>(sim.stats().events), static_cast<long long>(sim.stats().tc_collisions), gap, lowest);
  // At rest: micro-bounces of height ~ g (1 + Gamma) tc^2 / 8 ~ 2e-10 m; 1e-7 m is
  // a tenth of a micrometre, far below a real bounce.
  EXPECT_LT(gap, 1e-7);
  EXPECT_GT(sim.stats().tc_collisions, 0);
}

}  // namespace
}  // namespace shakelab::sim
