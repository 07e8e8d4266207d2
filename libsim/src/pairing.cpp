#include "shakelab/sim/pairing.hpp"

#include <cmath>
#include <numbers>

#include "shakelab/vision/error.hpp"

namespace shakelab::sim {

PhasePairing::PhasePairing(const PairingOptions& o) : o_(o) {
  SHAKELAB_ASSERT(o.exp_shake_hz > 0 && o.sim_shake_hz > 0 && o.sim_fps > 0);
}

std::int64_t PhasePairing::snapshot_for(double exp_time_s) {
  constexpr double kTwoPi = 2 * std::numbers::pi;
  const double periods = o_.exp_shake_hz * exp_time_s + o_.exp_phase_rad / kTwoPi;
  const double t_target = periods / o_.sim_shake_hz;
  if (!have_shift_) {
    shift_s_ = (-std::ceil((t_target - o_.sim_t0_s) * o_.sim_shake_hz - 0.5 * o_.sim_shake_hz / o_.sim_fps) +
                o_.shift_periods) /
               o_.sim_shake_hz;
    have_shift_ = true;
  }
  return std::llround((t_target + shift_s_ - o_.sim_t0_s) * o_.sim_fps);
}

}  // namespace shakelab::sim
