#include "shakelab/sim/collision.hpp"

#include <algorithm>

namespace shakelab::sim {

CollisionOutcome collide(Body b1, Body b2, Vec3 n, const ContactLaw& law, double q,
                         bool elastic, double min_separation_speed, Vec3 wall_velocity) {
  const bool wall = b2.inv_mass == 0.0;
  Vec3 spin = b1.radius * *b1.w;
  Vec3 v2 = wall ? wall_velocity : *b2.v;
  if (!wall) spin += b2.radius * *b2.w;
  const Vec3 g = *b1.v - v2 - cross(spin, n);
  const double g_n = dot(g, n);
  const Vec3 g_t = g - g_n * n;
  const double im = b1.inv_mass + b2.inv_mass;
  const double m_eff = 1.0 / im;
  const double e_n = elastic ? 1.0 : law.e_n;
  double jn = -m_eff * (1.0 + e_n) * g_n;
  if (g_n + jn * im < min_separation_speed) jn = m_eff * (min_separation_speed - g_n);
  CollisionOutcome out;
  out.g_n_before = g_n;
  out.g_n_after = g_n + jn * im;
  Vec3 j = jn * n;
  if (!elastic && law.mu > 0) {
    Vec3 jt = (-m_eff * q * (1.0 + law.beta0) / (1.0 + q)) * g_t;
    const double jt2 = norm2(jt), cap = law.mu * std::abs(jn);
    if (jt2 > cap * cap) {
      const double gt = std::sqrt(norm2(g_t));
      jt = (gt > 0 ? -cap / gt : 0.0) * g_t;
      out.sliding = true;
    }
    j += jt;
  }
  out.impulse = j;
  *b1.v += b1.inv_mass * j;
  const Vec3 nxj = cross(n, j);
  if (b1.radius > 0) *b1.w -= (b1.inv_mass / (q * b1.radius)) * nxj;
  if (!wall) {
    *b2.v -= b2.inv_mass * j;
    if (b2.radius > 0) *b2.w -= (b2.inv_mass / (q * b2.radius)) * nxj;
  }
  return out;
}

}  // namespace shakelab::sim
