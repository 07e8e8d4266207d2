#include "shakelab/sim/dynamics.hpp"

#include <algorithm>

namespace shakelab::sim {

Drive::Drive(const DriveConfig& c) : cfg_(c) {
  double scale = 1.0;
  if (c.shape == DriveShape::kBiparabola) {
    if (c.match == DriveMatch::kAcceleration) scale = kPi * kPi / 8.0;  // 32 A_bp f^2 = 4 pi^2 A f^2
    if (c.match == DriveMatch::kVelocity) scale = kPi / 4.0;            // 8 A_bp f = 2 pi A f
  }
  a_bp_ = c.amplitude_m * scale;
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
    acc_ = omega_ = 0;
    nseg_ = 1;
    seg_end_ = {kInf, kInf, kInf};
    return;
  }
  t_half_ = t0_ + 0.5 / f_;
  t_end_ = t0_ + 1.0 / f_;
  omega_ = 2.0 * kPi * f_;
  if (cfg_.shape == DriveShape::kBiparabola) {
    acc_ = 32.0 * a_bp_ * f_ * f_;
    nseg_ = 2;
    seg_end_ = {t_half_, t_end_, t_end_};
    return;
  }
  acc_ = a_bp_ * omega_ * omega_;
  // The box acceleration -A w^2 sin(w tau) equals -g at sin = g / (A w^2) = 1 / Gamma:
  // between those phases a free particle's gap to the base is convex, elsewhere concave.
  nseg_ = 1;
  seg_end_ = {t_end_, t_end_, t_end_};
  const double inv_gamma = acc_ > 0 ? cfg_.gravity_m_s2 / acc_ : 2.0;
  if (inv_gamma < 1.0) {
    const double u1 = std::asin(inv_gamma) / (2.0 * kPi);
    nseg_ = 3;
    seg_end_ = {t0_ + u1 / f_, t0_ + (0.5 - u1) / f_, t_end_};
  }
}

double Drive::peak_acceleration_m_s2() const {
  if (f_ <= 0) return 0.0;
  return cfg_.shape == DriveShape::kBiparabola ? 32.0 * a_bp_ * f_ * f_ : a_bp_ * omega_ * omega_;
}

double Drive::peak_speed_m_s() const {
  if (f_ <= 0) return 0.0;
  return cfg_.shape == DriveShape::kBiparabola ? 8.0 * a_bp_ * f_ : a_bp_ * omega_;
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
  if (cfg_.shape == DriveShape::kSine) return a_bp_ * std::sin(omega_ * (t - t0_));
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
  if (cfg_.shape == DriveShape::kSine) return a_bp_ * omega_ * std::cos(omega_ * (t - t0_));
  const double v0 = 8.0 * a_bp_ * f_;
  if (t < t_half_) return v0 - acc_ * (t - t0_);
  return -v0 + acc_ * (t - t_half_);
}

double Drive::a(double t) const {
  if (acc_ == 0) return 0.0;
  if (cfg_.shape == DriveShape::kSine) return -acc_ * std::sin(omega_ * (t - t0_));
  return t < t_half_ ? -acc_ : acc_;
}

double Drive::wall_contact_time(double t, double zp, double vp, double g, double offset_m, bool lid) const {
  const double t_seg = segment_end_s(segment(t));
  if (acc_ == 0 || cfg_.shape == DriveShape::kBiparabola) {
    // Parabola against parabola: one quadratic, valid up to the segment's end.
    const double zb = z(t), vb = v(t), ab = a(t);
    const double dt = lid ? contact_time(zb + offset_m - zp, vb - vp, ab + g)
                          : contact_time(zp - offset_m - zb, vp - vb, -g - ab);
    return t + dt < t_seg ? t + dt : kInf;
  }
  // Sine: gap h(s) = sgn (zp + vp (s - t) - g (s - t)^2 / 2 - A sin(w (s - t0)) - offset).
  const double sgn = lid ? -1.0 : 1.0;
  const double A = a_bp_, w = omega_, t0 = t0_;
  {
    // Cheap rejection (no sine evaluated): |z_box| <= A, and the particle's height
    // over the segment lies between its values at the ends and (for the lid) its apex.
    const double d = t_seg - t, z_end = zp + (vp - 0.5 * g * d) * d;
    if (!lid && std::min(zp, z_end) - offset_m - A > 0) return kInf;
    if (lid) {
      double z_top = std::max(zp, z_end);
      if (vp > 0 && g > 0 && vp / g < d) z_top = zp + 0.5 * vp * vp / g;
      if (offset_m - A - z_top > 0) return kInf;
    }
  }
  auto h = [&](double s) {
    const double d = s - t;
    return sgn * (zp + (vp - 0.5 * g * d) * d - A * std::sin(w * (s - t0)) - offset_m);
  };
  auto hp = [&](double s) { return sgn * (vp - g * (s - t) - A * w * std::cos(w * (s - t0))); };
  auto hpp = [&](double s) { return sgn * (-g + A * w * w * std::sin(w * (s - t0))); };
  // On the segment h'' has one sign (up to the exact split phase for this g; a
  // one-ulp sliver of the other sign is harmless), so h' is monotone: split at h'= 0
  // into at most two pieces on which h is monotone.
  double pieces[3] = {t, t_seg, t_seg};
  int n = 1;
  const double d0 = hp(t), d1 = hp(t_seg);
  const bool dec0 = d0 < 0 || (d0 == 0 && d1 < 0);  // h decreasing on the first piece
  if (dec0 != (d1 < 0)) {
    // Root of h' between t and t_seg: bracket_root wants f(lo) > 0 >= f(hi).
    const double sgn_d = dec0 ? -1.0 : 1.0;
    const double tm = bracket_root([&](double s) { return sgn_d * hp(s); },
                                   [&](double s) { return sgn_d * hpp(s); }, t, t_seg);
    pieces[1] = tm;
    n = 2;
  }
  for (int k = 0; k < n; ++k) {
    const double lo = pieces[k], hi = pieces[k + 1];
    const bool decreasing = k == 0 ? dec0 : !dec0;
    if (!decreasing) continue;  // receding or moving apart on this piece
    const double h_lo = h(lo);
    if (h_lo <= 0) return lo;   // in contact and approaching (or at the turning point)
    if (h(hi) > 0) continue;    // monotone and positive at both ends: no contact
    return bracket_root(h, hp, lo, hi);
  }
  return kInf;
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
