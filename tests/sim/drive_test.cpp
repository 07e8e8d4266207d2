// The bi-parabolic drive, sweeps, initial states, fields and the periodic-y box.
#include <gtest/gtest.h>

#include <cmath>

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
