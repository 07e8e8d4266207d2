#include "shakelab/sim/observables.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace shakelab::sim {

double segregation_index(const std::vector<double>& coord, const std::vector<int>& species,
                         double lo_m, double bin_m, int bins) {
  std::vector<double> n[2] = {std::vector<double>(static_cast<std::size_t>(bins), 0.0),
                              std::vector<double>(static_cast<std::size_t>(bins), 0.0)};
  for (std::size_t i = 0; i < coord.size(); ++i) {
    const int b = std::clamp(static_cast<int>(std::floor((coord[i] - lo_m) / bin_m)), 0, bins - 1);
    n[species[i] ? 1 : 0][static_cast<std::size_t>(b)] += 1.0;
  }
  double gs = 0, gg = 0, ss = 0;
  for (std::size_t b = 0; b < static_cast<std::size_t>(bins); ++b) {
    gs += n[0][b] * n[1][b];
    gg += n[0][b] * n[0][b];
    ss += n[1][b] * n[1][b];
  }
  if (gg == 0 || ss == 0) return std::numeric_limits<double>::quiet_NaN();
  return 1.0 - gs / std::sqrt(gg * ss);
}

Observation observe(const Simulation& sim, double t) {
  Observation o;
  o.time_s = t;
  const auto& cfg = sim.config();
  o.box_z_m = cfg.periodic[2] ? 0.0 : sim.box_z(t);
  const int n = sim.size();
  std::vector<double> x(static_cast<std::size_t>(n)), z(static_cast<std::size_t>(n));
  std::vector<int> sp(static_cast<std::size_t>(n));
  std::vector<Vec3> v(static_cast<std::size_t>(n));
  Vec3 p_tot;
  double m_tot = 0, count[2] = {0, 0};
  for (int i = 0; i < n; ++i) {
    const auto ii = static_cast<std::size_t>(i);
    const Vec3 r = sim.position(i, t);
    v[ii] = sim.velocity(i, t);
    x[ii] = r.x;
    z[ii] = r.z - o.box_z_m;
    sp[ii] = sim.particle(i).species;
    const double m = sim.mass(i);
    p_tot += m * v[ii];
    m_tot += m;
    count[sp[ii]] += 1;
    o.com_z_m[sp[ii]] += r.z;
    o.ke_trans_J[sp[ii]] += 0.5 * m * norm2(v[ii]);
    const Vec3 w = sim.angular_velocity(i);
    o.ke_rot_J[sp[ii]] += 0.5 * cfg.inertia_factor * m * sim.radius() * sim.radius() * norm2(w);
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Vec3 u = m_tot > 0 ? (1.0 / m_tot) * p_tot : Vec3{};
  double mc2[2] = {0, 0}, c2 = 0;
  for (int i = 0; i < n; ++i) {
    const auto ii = static_cast<std::size_t>(i);
    const double cc = norm2(v[ii] - u);
    mc2[sp[ii]] += sim.mass(i) * cc;
    c2 += cc;
  }
  for (int s = 0; s < 2; ++s) o.com_z_m[s] = count[s] > 0 ? o.com_z_m[s] / count[s] : nan;
  for (int s = 0; s < 2; ++s) o.mean_mc2_J[s] = count[s] > 0 ? mc2[s] / count[s] : nan;
  o.energy_ratio = (count[0] > 0 && count[1] > 0 && mc2[0] > 0) ? (mc2[1] / count[1]) / (mc2[0] / count[0]) : nan;
  o.granular_temperature_m2_s2 = n > 0 ? c2 / (3.0 * n) : 0.0;
  const double d = cfg.diameter_m;
  const int bx = std::max(1, static_cast<int>(std::ceil(cfg.length_m / d)));
  const int bz = std::max(1, static_cast<int>(std::ceil(cfg.height_m / d)));
  o.delta_x = segregation_index(x, sp, 0.0, d, bx);
  o.delta_z = segregation_index(z, sp, 0.0, d, bz);
  return o;
}

FieldAverager::FieldAverager(double length_m, double height_m, double depth_m, double cell_m,
                             double particle_volume_m3)
    : L_(length_m), H_(height_m), D_(depth_m), cell_(cell_m), vp_(particle_volume_m3) {
  nx_ = std::max(1, static_cast<int>(std::ceil(L_ / cell_ - 1e-9)));
  nz_ = std::max(1, static_cast<int>(std::ceil(H_ / cell_ - 1e-9)));
  const auto cells = static_cast<std::size_t>(nx_) * nz_;
  count_.assign(cells, 0.0);
  vsum_x_.assign(cells, 0.0);
  vsum_z_.assign(cells, 0.0);
}

void FieldAverager::add(const Simulation& sim, double t) {
  const double zb = sim.config().periodic[2] ? 0.0 : sim.box_z(t);
  for (int i = 0; i < sim.size(); ++i) {
    const Vec3 r = sim.position(i, t), v = sim.velocity(i, t);
    const int cx = std::clamp(static_cast<int>(std::floor(r.x / cell_)), 0, nx_ - 1);
    const int cz = std::clamp(static_cast<int>(std::floor((r.z - zb) / cell_)), 0, nz_ - 1);
    const auto c = static_cast<std::size_t>(cz) * nx_ + cx;
    count_[c] += 1;
    vsum_x_[c] += v.x;
    vsum_z_[c] += v.z;
  }
  ++samples_;
}

std::vector<double> FieldAverager::solid_fraction() const {
  std::vector<double> out(count_.size(), 0.0);
  if (samples_ == 0) return out;
  const double cell_volume = cell_ * cell_ * D_;
  for (std::size_t c = 0; c < out.size(); ++c) out[c] = count_[c] * vp_ / (cell_volume * samples_);
  return out;
}

std::vector<double> FieldAverager::mean_velocity(int axis) const {
  const auto& s = axis == 0 ? vsum_x_ : vsum_z_;
  std::vector<double> out(count_.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t c = 0; c < out.size(); ++c)
    if (count_[c] > 0) out[c] = s[c] / count_[c];
  return out;
}

}  // namespace shakelab::sim
