// The bi-parabolic drive, sweeps, initial states, fields and the periodic-y box.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "shakelab/sim/sim.hpp"
#include "test_support.hpp"

namespace shakelab::sim {
namespace {

TEST(Drive, BiParabolaMatchesSineAmplitudeZerosAndPeriod) {
  DriveConfig c;
  c.amplitude_m = 3e-3;
  c.shake_hz = 27.3;
  Drive d(c);
  const double T = 1 / c.shake_hz;
  // Round-off of a few operations on millimetre values: 1e-15 m.
  EXPECT_NEAR(d.z(0), 0, 1e-15);
  EXPECT_NEAR(d.z(T / 4), 3e-3, 1e-15);
  EXPECT_NEAR(d.z(T / 2), 0, 1e-15);
  EXPECT_NEAR(d.z(3 * T / 4), -3e-3, 1e-15);
  // Velocity continuous at the half period; acceleration -/+ 32 A f^2.
  EXPECT_NEAR(d.v(T / 2 - 1e-12), d.v(T / 2), 1e-9);
  EXPECT_NEAR(d.a(0.1 * T), -32 * 3e-3 * c.shake_hz * c.shake_hz, 1e-9);
  EXPECT_NEAR(d.a(0.6 * T), 32 * 3e-3 * c.shake_hz * c.shake_hz, 1e-9);
  // Acceleration matching scales the stroke by pi^2/8.
  c.match = DriveMatch::kAcceleration;
  EXPECT_NEAR(Drive(c).amplitude_bp_m(), 3e-3 * kPi * kPi / 8, 1e-18);
}

TEST(Drive, VelocityMatchAndExactSine) {
  DriveConfig c;
  c.amplitude_m = 3e-3;
  c.shake_hz = 27.3;
  const double w = 2 * kPi * c.shake_hz, T = 1 / c.shake_hz;
  // Bi-parabola matched in peak velocity: A_bp = pi A / 4, peak speed 8 A_bp f = 2 pi A f.
  c.match = DriveMatch::kVelocity;
  const Drive dv(c);
  EXPECT_NEAR(dv.amplitude_bp_m(), kPi / 4 * 3e-3, 1e-18);
  EXPECT_NEAR(dv.peak_speed_m_s(), w * 3e-3, 1e-15);
  EXPECT_NEAR(dv.v(0), w * 3e-3, 1e-15);
  EXPECT_NEAR(dv.peak_acceleration_m_s2(), 8 * kPi * 3e-3 * c.shake_hz * c.shake_hz, 1e-12);
  // The sine itself: z, v, a at its quarter points; segments split where a = -g.
  c.match = DriveMatch::kAmplitude;
  c.shape = DriveShape::kSine;
  const Drive ds(c);
  EXPECT_NEAR(ds.z(T / 4), 3e-3, 1e-15);
  EXPECT_NEAR(ds.z(3 * T / 4), -3e-3, 1e-15);
  EXPECT_NEAR(ds.v(0), w * 3e-3, 1e-15);
  EXPECT_NEAR(ds.a(T / 4), -w * w * 3e-3, 1e-11);
  EXPECT_NEAR(ds.a(ds.segment_end_s(0)), -9.81, 1e-11);
  EXPECT_NEAR(ds.a(ds.segment_end_s(1)), -9.81, 1e-11);
  EXPECT_EQ(ds.segment(0.0), 0);
  EXPECT_EQ(ds.segment(T / 4), 1);
  EXPECT_EQ(ds.segment(0.9 * T), 2);
}

// Reference for the sine's wall contacts: march the gap in steps of 1e-4 of the
// segment from t, and bisect the first step where the gap is <= 0 while closing (or
// at t if already in contact and closing). Independent of bracket_root's Newton.
double marched_contact(const Drive& d, double t, double zp, double vp, double g, double off, bool lid) {
  const double sgn = lid ? -1 : 1, t_seg = d.segment_end_s(d.segment(t));
  auto h = [&](double s) { return sgn * (zp + vp * (s - t) - 0.5 * g * (s - t) * (s - t) - d.z(s) - off); };
  auto hp = [&](double s) { return sgn * (vp - g * (s - t) - d.v(s)); };
  if (h(t) <= 0 && hp(t) < 0) return t;
  const int n = 10000;
  double a = t;
  for (int k = 1; k <= n; ++k) {
    double b = t + (t_seg - t) * k / n;
    if (h(b) <= 0 && h(a) > 0) {
      for (int it = 0; it < 200; ++it) {
        const double m = 0.5 * (a + b);
        if (m <= a || m >= b) break;
        (h(m) > 0 ? a : b) = m;
      }
      return b;
    }
    if (h(b) <= 0 && hp(b) >= 0 && h(a) <= 0 && hp(a) < 0) return a;  // turning inside an overlap
    a = b;
  }
  return kInf;
}

TEST(Drive, SineWallContactsMatchMarchingAndBisection) {
  DriveConfig c;
  c.amplitude_m = 3e-3;
  c.shake_hz = 27.3;
  c.shape = DriveShape::kSine;
  const Drive d(c);
  const double T = 1 / c.shake_hz, R = 0.5e-3, g = 9.81;
  std::mt19937_64 rng(test::test_seed(11));
  std::uniform_real_distribution<double> u(0, 1);
  int found = 0;
  const int trials = static_cast<int>(2000 * test::test_scale()) + 50;
  for (int k = 0; k < trials; ++k) {
    const double t = u(rng) * T * 0.999;
    // Particles from just above the base to a few diameters up, moving either way.
    const double zp = d.z(t) + R + 1e-3 * (k % 5 == 0 ? 0.0 : 4 * u(rng));
    const double vp = d.v(t) + (u(rng) - 0.5) * 1.0;
    const double mine = d.wall_contact_time(t, zp, vp, g, R, false);
    const double ref = marched_contact(d, t, zp, vp, g, R, false);
    if (ref == kInf) {
      // The marching can miss a graze thinner than its step; the exact finder may
      // not invent a contact either: allow only contacts that really touch.
      if (mine < kInf) {
        const double dz = zp + vp * (mine - t) - 0.5 * g * (mine - t) * (mine - t) - d.z(mine) - R;
        EXPECT_LT(std::abs(dz), 1e-15) << "trial " << k;
      }
      continue;
    }
    ++found;
    // Both bracket the same first root to round-off: a time of ~0.03 s resolves
    // ~1e-17 s; the gap's round-off (1e-19 m) over closing speeds down to ~1e-3 m/s
    // gives 1e-16 s; 1e-13 s covers grazing contacts. Far below any event spacing.
    EXPECT_NEAR(mine, ref, 1e-13) << "trial " << k << " t " << t << " zp " << zp << " vp " << vp;
  }
  EXPECT_GT(found, trials / 10);  // the test really exercised contacts
}

TEST(Drive, SweepGoesUpThenBackDown) {
  DriveConfig c;
  c.amplitude_m = 3e-3;
  c.shake_hz = 20;
  c.sweep_rate_hz_per_s = 10;
  c.sweep_end_hz = 25;
  c.sweep_return = true;
  Drive d(c);
  double f_max = 0;
  int periods = 0;
  for (; periods < 100000; ++periods) {
    d.advance_period();
    f_max = std::max(f_max, d.shake_hz());
    EXPECT_NEAR(d.z(d.period_start_s()), 0.0, 1e-15);
    if (f_max == 25 && d.shake_hz() == 20) break;
  }
  EXPECT_DOUBLE_EQ(f_max, 25.0);
  EXPECT_DOUBLE_EQ(d.shake_hz(), 20.0);
  // Up and down at 10 Hz/s over 5 Hz each way: 0.5 s each at ~22.5 periods/s.
  EXPECT_NEAR(periods, 22.5, 2);
}

TEST(Fill, InitialStatesAndFields) {
  Scene s;
  s.length_d = 30;
  s.settle_s = 0;
  s.initial = InitialState::kSteelOnTop;
  FillResult f = fill_and_settle(s);
  Simulation sim(s.system());
  for (const auto& p : f.particles) sim.add_particle(p.r, p.v, p.w, p.species);
  sim.start(0);
  Observation o = observe(sim, 0);
  // Steel above glass on the starting lattice: vertically separated layers.
  EXPECT_GT(o.com_z_m[1], o.com_z_m[0]);
  EXPECT_GT(o.delta_z, 0.6);
  FieldAverager fa(s.length_d * 1e-3, s.height_d * 1e-3, s.depth_d * 1e-3, 2e-3, kPi * 1e-9 / 6);
  fa.add(sim, 0);
  double total = 0;
  for (double v : fa.solid_fraction()) total += v * 2e-3 * 2e-3 * s.depth_d * 1e-3;
  // Every particle is counted once: the solid volume adds up to N v_p (round-off).
  EXPECT_NEAR(total, sim.size() * kPi * 1e-9 / 6, 1e-15);
}

TEST(Fill, SideBySideStartsHorizontallySegregated) {
  Scene s;
  s.length_d = 40;
  s.settle_s = 0;
  s.initial = InitialState::kSideBySide;
  const FillResult f = fill_and_settle(s);
  const double d = s.diameter_m;
  double x_max_glass = 0, x_min_steel = s.length_d * d, z_glass = 0, z_steel = 0;
  int ng = 0, ns = 0;
  for (const auto& p : f.particles) {
    if (p.species == 0) x_max_glass = std::max(x_max_glass, p.r.x), z_glass += p.r.z, ++ng;
    else x_min_steel = std::min(x_min_steel, p.r.x), z_steel += p.r.z, ++ns;
  }
  ASSERT_EQ(ng, s.n_glass());
  ASSERT_EQ(ns, s.n_steel());
  // Glass holds the lattice columns next to the left wall, steel the rest: at most the one
  // column on the boundary (spacing 1.05 d) holds both.
  EXPECT_LE(x_max_glass, x_min_steel + 1e-12);
  Simulation sim(s.system());
  for (const auto& p : f.particles) sim.add_particle(p.r, p.v, p.w, p.species);
  sim.start(0);
  const Observation o = observe(sim, 0);
  // Equal fills side by side: one shared 1 d bin at most, so delta_x near 1, and the two
  // species stand at the same mean height (within one lattice spacing, 1.05 d).
  EXPECT_GT(o.delta_x, 0.9);
  EXPECT_LT(o.delta_z, 0.2);
  EXPECT_NEAR(z_glass / ng, z_steel / ns, 1.05 * d);
}

TEST(Physics, PeriodicYBedNeverOverlaps) {
  Scene s;
  s.length_d = 40;
  s.periodic_y = true;
  s.settle_s = 0.01;
  const FillResult fill = fill_and_settle(s);
  Simulation sim(s.system());
  for (const auto& p : fill.particles) sim.add_particle(p.r, p.v, p.w, p.species);
  sim.start(0.0);
  sim.run_until(kInf, static_cast<std::int64_t>(3e5 * test::test_scale()));
  // Same bar as the walled bed: 1e-9 d is far above round-off, far below a leak.
  const StateCheck c = sim.check_state(sim.time(), 1e-12);
  EXPECT_EQ(c.overlapping_pairs, 0);
  EXPECT_EQ(c.wall_violations, 0);
}

}  // namespace
}  // namespace shakelab::sim
