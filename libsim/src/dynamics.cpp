#include "shakelab/sim/dynamics.hpp"

#include <algorithm>

namespace shakelab::sim {

Drive::Drive(const DriveConfig& c) : cfg_(c) {
  a_bp_ = c.amplitude_m * (c.match_acceleration ? kPi * kPi / 8.0 : 1.0);
  f_ = c.shake_hz;
  start_hz_ = c.shake_hz;
  rate_ = c.sweep_rate_hz_per_s;
  end_hz_ = c.sweep_end_hz;
  t0_ = 0.0;
  period_ = 0;
  refresh();
}

void Drive::refresh() {
  if (f_ <= 0) {
    t_half_ = t_end_ = kInf;
    acc_ = 0;
    return;
  }
  t_half_ = t0_ + 0.5 / f_;
  t_end_ = t0_ + 1.0 / f_;
  acc_ = 32.0 * a_bp_ * f_ * f_;
}

void Drive::advance_period() {
  if (f_ <= 0) return;
  const double period_s = 1.0 / f_;
  t0_ = t_end_;
  ++period_;
  if (rate_ != 0) {
    f_ += rate_ * period_s;
    if (rate_ > 0 && f_ >= end_hz_) {
      f_ = end_hz_;
      if (cfg_.sweep_return && !returning_) {
        rate_ = -rate_;
        returning_ = true;
      } else {
        rate_ = 0;
      }
    } else if (rate_ < 0 && f_ <= start_hz_) {
      f_ = start_hz_;
      rate_ = 0;
    }
  }
  refresh();
}

double Drive::z(double t) const {
  if (acc_ == 0) return 0.0;
  const double v0 = 8.0 * a_bp_ * f_;
  if (t < t_half_) {
    const double tau = t - t0_;
    return v0 * tau - 0.5 * acc_ * tau * tau;
  }
  const double tau = t - t_half_;
  return -v0 * tau + 0.5 * acc_ * tau * tau;
}

double Drive::v(double t) const {
  if (acc_ == 0) return 0.0;
  const double v0 = 8.0 * a_bp_ * f_;
  if (t < t_half_) return v0 - acc_ * (t - t0_);
  return -v0 + acc_ * (t - t_half_);
}

void Drive::set_state(const State& s) {
  f_ = s.f;
  t0_ = s.t0;
  rate_ = s.rate;
  end_hz_ = s.end_hz;
  start_hz_ = s.start_hz;
  period_ = s.period;
  returning_ = s.returning != 0;
  refresh();
}

}  // namespace shakelab::sim
