#pragma once
// Pairing experiment frames with simulation snapshots in drive phase: the
// experiment's base moves as A sin(2 pi f_e t + phase), the simulation's as
// A sin(2 pi f_s t); a frame at time t is `f_e t + phase / 2 pi` periods into the
// drive, which is mapped onto the simulation's time axis and rounded to the nearest
// snapshot (phase error at most half a snapshot interval: 180 f_s / fps degrees).
#include <cstdint>

namespace shakelab::sim {

struct PairingOptions {
  double exp_shake_hz = 0;      // f_e, Hz (> 0)
  double exp_phase_rad = 0;     // experiment's base phase at t = 0
  double sim_shake_hz = 0;      // f_s, Hz (> 0)
  double sim_fps = 0;           // snapshot rate, frames/s (> 0)
  double sim_t0_s = 0;          // time of the first snapshot
  std::int64_t sim_frames = 0;  // snapshots in the file
  int shift_periods = 0;        // pair this many drive periods later
};

class PhasePairing {
 public:
  explicit PhasePairing(const PairingOptions& o);
  // The snapshot for an experiment frame at exp_time_s: < 0 before the simulation
  // starts (skip the frame), >= sim_frames past its end (stop). The first call fixes
  // the whole-period shift that puts the first target at most half a snapshot after
  // the simulation's start, so the simulation is used from its beginning.
  std::int64_t snapshot_for(double exp_time_s);
  // Largest phase error of a pairing, degrees.
  double max_phase_error_deg() const { return 180.0 * o_.sim_shake_hz / o_.sim_fps; }

 private:
  PairingOptions o_;
  bool have_shift_ = false;
  double shift_s_ = 0;
};

}  // namespace shakelab::sim
