// Pairing experiment frames with simulation snapshots in drive phase.
#include "shakelab/sim/pairing.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace shakelab::sim {
namespace {

TEST(PhasePairing, SamePhaseSameRateIsTheIdentityFromTheStart) {
  PhasePairing p({25.0, 0.0, 25.0, 1000.0, 0.0, 400, 0});
  for (int k = 0; k < 100; ++k) EXPECT_EQ(p.snapshot_for(k / 1000.0), k);
  EXPECT_NEAR(p.max_phase_error_deg(), 4.5, 1e-12);  // 180 x 25 / 1000
}

TEST(PhasePairing, PhaseOffsetShiftsByThatFractionOfAPeriod) {
  // A quarter period ahead (phase pi/2) at 25 Hz, 1000 frames/s: 10 snapshots. The
  // first target is moved back by a whole period so that the simulation is used
  // from its start: the experiment's first 30 frames (less than a period) map
  // before it (< 0: skipped), frame 30 pairs with snapshot 0.
  PhasePairing p({25.0, std::numbers::pi / 2, 25.0, 1000.0, 0.0, 400, 0});
  EXPECT_EQ(p.snapshot_for(0.0), -30);
  EXPECT_EQ(p.snapshot_for(0.030), 0);
  EXPECT_EQ(p.snapshot_for(0.035), 5);
  PhasePairing later({25.0, std::numbers::pi / 2, 25.0, 1000.0, 0.0, 400, 1});
  EXPECT_EQ(later.snapshot_for(0.0), 10);  // one period (40 snapshots) later
}

TEST(PhasePairing, DifferentFrequenciesMatchPeriodsNotSeconds) {
  // Experiment at 20 Hz, simulation at 40 Hz: a time t of the experiment is t / 2 of
  // the simulation (the same number of periods).
  PhasePairing p({20.0, 0.0, 40.0, 1000.0, 0.0, 400, 0});
  const auto j0 = p.snapshot_for(0.0);
  EXPECT_EQ(j0, 0);
  EXPECT_EQ(p.snapshot_for(0.020), 10);
  EXPECT_EQ(p.snapshot_for(0.050), 25);
}

}  // namespace
}  // namespace shakelab::sim
