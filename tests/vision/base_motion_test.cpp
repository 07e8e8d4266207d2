// Base-phase detection (sine fit of the base motion) against frames with a known
// base motion.
#include "shakelab/vision/base_motion.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "memory_source.hpp"
#include "moving_base.hpp"
#include "shakelab/vision/error.hpp"

namespace shakelab::vision {
namespace {

using test::moving_base;

TEST(BaseMotion, RecoversPhaseAndAmplitude) {
  const double f = 27.3, fps = 1000, phase = 1.1, amp = 3.0;
  test::MemorySource src(moving_base(300, fps, f, amp, phase), fps);
  const BasePhaseEstimate e = estimate_base_phase(src, f, 300);
  EXPECT_EQ(e.frames, 300);
  // The fit measures the shift against the first frame, so the constant term
  // absorbs z(0); amplitude and phase are those of the sine. Tolerances: the
  // parabolic sub-pixel refinement of a ramp edge is biased by up to ~0.1 px.
  EXPECT_NEAR(e.amplitude_px, amp, 0.15);
  EXPECT_NEAR(std::remainder(e.phase_rad - phase, 2 * std::numbers::pi), 0.0, 0.05);
  EXPECT_LT(e.rms_residual_px, 0.2);
}

TEST(BaseMotion, TooFewFramesNamesTheSource) {
  test::MemorySource src(moving_base(5, 1000, 27.3, 3, 0), 1000);
  try {
    estimate_base_phase(src, 27.3, 100);
    FAIL() << "fitted 5 frames";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'memory' gives only 5 frames"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace shakelab::vision
