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

SystemConfig ball_box(double gamma, double e, double tc, DriveShape shape = DriveShape::kBiparabola) {
  SystemConfig c;
  c.diameter_m = 1e-3;
  c.length_m = c.depth_m = 3e-3;
  c.height_m = 0.2;
  c.drive.amplitude_m = 1e-3;
  c.drive.shake_hz = std::sqrt(gamma * 9.81 / (4 * kPi * kPi * 1e-3));
  c.drive.shape = shape;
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


// The same check on the exact sine drive: the reference marches the gap to the sine
// A sin(2 pi f t) written from its definition and bisects (no Newton, no segments).
TEST(Ball, SineBounceTimesMatchIndependentComputation) {
  const double gamma = 4.0, e = 0.8;
  const SystemConfig c = ball_box(gamma, e, 0.0, DriveShape::kSine);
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
  const double A = c.drive.amplitude_m, f = c.drive.shake_hz, R = 0.5e-3, g = 9.81;
  auto next_bounce = [&](double t0, double z, double v) {
    auto gap = [&](double t) { return z + v * (t - t0) - 0.5 * g * (t - t0) * (t - t0) - R - A * std::sin(2 * kPi * f * t); };
    const double dt = 1e-5 / f;
    double a = t0 + 1e-3 * dt, b = a + dt;
    while (gap(b) > 0) { a = b; b += dt; }
    for (int it = 0; it < 200; ++it) {
      const double m = 0.5 * (a + b);
      if (m <= a || m >= b) break;
      (gap(m) > 0 ? a : b) = m;
    }
    return 0.5 * (a + b);
  };
  double worst = std::abs(next_bounce(0.0, 5e-3, 0.0) - bounces[0].t);
  for (int k = 1; k < n; ++k) {
    const Bounce& b = bounces[static_cast<std::size_t>(k - 1)];
    worst = std::max(worst, std::abs(next_bounce(b.t, b.z, b.v) - bounces[static_cast<std::size_t>(k)].t));
  }
  std::printf("sine: %d bounces up to t = %.4f s; largest difference %.3g s\n", n, bounces.back().t, worst);
  // As for the bi-parabola: the reference evaluates sin at the global time t
  // (~1e-14 s resolution at t ~ 20 s), the simulator in period-local time; grazing
  // impacts amplify by 1/impact speed. 1e-11 s is ten orders below a period.
  EXPECT_LT(worst, 1e-11);
}

// Mehta & Luck (PRL 65, 393, 1990): a completely inelastic ball on a sine plate
// leaves the plate where its acceleration is -g (sin(w t) = 1/Gamma) and, for
// 1 < Gamma < sqrt(1 + pi^2) = 3.72, lands again before the next take-off: period-1
// motion, one flight per period. Above, the flight outlasts the period and the
// motion leaves period-1. e_n = 0.01 stands in for e = 0 (the TC floor ends the
// chatter), so take-off is resolved to ~t_c.
struct Flights {
  std::vector<double> takeoff_phase, duration;  // of flights longer than 5 % of a period
};

Flights inelastic_ball_flights(double gamma, int periods) {
  const SystemConfig c = ball_box(gamma, 0.01, 1e-6, DriveShape::kSine);
  Simulation sim(c);
  sim.add_particle({1.5e-3, 1.5e-3, 1.2e-3}, {}, {}, 0);
  const double T = 1 / c.drive.shake_hz;
  double last = -1;
  Flights out;
  sim.on_collision = [&](const CollisionRecord& r) {
    if (r.j != -1 - kBase) return;
    if (last >= 10 * T && r.t - last > 0.05 * T) {  // after a transient of 10 periods
      out.takeoff_phase.push_back(last / T - std::floor(last / T));
      out.duration.push_back((r.t - last) / T);
    }
    last = r.t;
  };
  sim.start(0.0);
  EXPECT_TRUE(sim.run_until(periods * T, 50000000));
  return out;
}

TEST(Ball, MehtaLuckPeriodOneBelowSqrtOnePlusPiSquared) {
  const double gamma = 3.0;
  const Flights fl = inelastic_ball_flights(gamma, 40);
  ASSERT_GE(fl.duration.size(), 25u);
  // Hand computation: take-off at theta0 = asin(1/Gamma) with the plate's speed
  // A w cos(theta0); landing where z_ball = z_plate again (bisection in phase).
  const double th0 = std::asin(1 / gamma);
  auto rel = [&](double th) {  // (z_ball - z_plate) / A against phase th (rad), g = A w^2 / Gamma
    const double s = th - th0;
    return std::sin(th0) + std::cos(th0) * s - 0.5 * s * s / gamma - std::sin(th);
  };
  double a = th0 + 0.1, b = th0 + 2 * kPi;
  ASSERT_GT(rel(a), 0);
  ASSERT_LT(rel(b), 0);
  for (int it = 0; it < 200; ++it) (rel(0.5 * (a + b)) > 0 ? a : b) = 0.5 * (a + b);
  const double flight_hand = (0.5 * (a + b) - th0) / (2 * kPi);  // periods
  std::printf("Gamma = 3: %zu flights; take-off phase %.5f (hand %.5f), flight %.5f T (hand %.5f T)\n",
              fl.duration.size(), fl.takeoff_phase.back(), th0 / (2 * kPi), fl.duration.back(), flight_hand);
  EXPECT_LT(flight_hand, 1.0);
  for (std::size_t k = 0; k < fl.duration.size(); ++k) {
    // Take-off is resolved to the TC floor's micro-bounce spacing (~t_c = 1e-6 s,
    // 3e-5 periods here) plus the e = 0.01 landing chatter; 1e-3 of a period is
    // far below the difference between drives (the bi-parabola launches at phase 0).
    EXPECT_NEAR(fl.takeoff_phase[k], th0 / (2 * kPi), 1e-3) << k;
    EXPECT_NEAR(fl.duration[k], flight_hand, 2e-3) << k;
  }
}

TEST(Ball, MehtaLuckLeavesPeriodOneAboveTheThreshold) {
  const Flights fl = inelastic_ball_flights(4.5, 60);
  ASSERT_GE(fl.duration.size(), 10u);
  double lo = kInf, hi = -kInf;
  for (double p : fl.takeoff_phase) lo = std::min(lo, p), hi = std::max(hi, p);
  double longest = 0;
  for (double d : fl.duration) longest = std::max(longest, d);
  std::printf("Gamma = 4.5: %zu flights, take-off phases %.4f-%.4f, longest flight %.3f T\n", fl.duration.size(), lo,
              hi, longest);
  // Beyond sqrt(1 + pi^2) a flight from the sticking take-off lasts longer than a
  // period, so the motion cannot repeat every period with one flight.
  EXPECT_GT(longest, 1.0);
}

}  // namespace
}  // namespace shakelab::sim
