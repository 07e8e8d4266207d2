// Tests of the contact-time roots and the rough-sphere collision rule.
#include "shakelab/sim/collision.hpp"

#include <gtest/gtest.h>

#include <random>

#include "test_support.hpp"

namespace shakelab::sim {
namespace {

TEST(ContactTime, StableCases) {
  // Overlapping and approaching: now; overlapping and receding: never (a >= 0).
  EXPECT_EQ(contact_time(-1e-18, -1.0, 0.0), 0.0);
  EXPECT_EQ(contact_time(-1e-18, 1.0, 2.0), kInf);
  // Overlapping, receding, decelerating (ball on a base under gravity): the gap
  // opens and closes again at the second root, ~ 2 b / |a|.
  EXPECT_NEAR(contact_time(-1e-18, 1.0, -10.0), 0.2, 1e-15);
  // Overlapping and never separating: the turning point.
  EXPECT_DOUBLE_EQ(contact_time(-1.0, 1.0, -10.0), 0.1);
  // Apart: linear and quadratic first roots.
  EXPECT_DOUBLE_EQ(contact_time(1.0, -2.0, 0.0), 0.5);
  EXPECT_EQ(contact_time(1.0, 2.0, 0.0), kInf);
  EXPECT_NEAR(contact_time(1.0, 0.0, -2.0), 1.0, 1e-15);
  // A pair at distance 3 approaching head-on at speed 1: touches (sigma = 1) at t = 2.
  EXPECT_NEAR(pair_contact_time({3, 0, 0}, {-1, 0, 0}, 1.0), 2.0, 1e-15);
  EXPECT_EQ(pair_contact_time({3, 0, 0}, {0, 1, 0}, 1.0), kInf);  // misses
}

TEST(ContactTime, CancellationFreeForTinyRoots) {
  // Gap 1e-20 closing at 1 m/s: the naive (-b - sqrt(b^2 - 2ac))/a loses every
  // digit; the stable form must give 1e-20 to round-off.
  EXPECT_NEAR(contact_time(1e-20, -1.0, 1e3), 1e-20, 1e-35);
}

struct TwoBody {
  Vec3 r1, r2, v1, v2, w1, w2;
  double m1, m2, R;
};

Vec3 angular_momentum(const TwoBody& b, double q) {
  // About the origin: r x m v + I w for both spheres.
  return cross(b.r1, b.m1 * b.v1) + cross(b.r2, b.m2 * b.v2) + (q * b.m1 * b.R * b.R) * b.w1 +
         (q * b.m2 * b.R * b.R) * b.w2;
}

TEST(Collision, ConservesMomentumAndAngularMomentumAndRestitution) {
  const auto seed = test::test_seed(7);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  const double q = 0.4;
  for (int trial = 0; trial < 200; ++trial) {
    TwoBody b;
    b.R = 0.5e-3;
    b.m1 = 1e-6;
    b.m2 = 3.06e-6;
    Vec3 n{u(rng), u(rng), u(rng)};
    n = (1.0 / std::sqrt(norm2(n))) * n;
    b.r2 = {u(rng), u(rng), u(rng)};
    b.r1 = b.r2 + (2 * b.R) * n;
    b.v1 = {u(rng), u(rng), u(rng)};
    b.v2 = {u(rng), u(rng), u(rng)};
    b.w1 = {1e3 * u(rng), 1e3 * u(rng), 1e3 * u(rng)};
    b.w2 = {1e3 * u(rng), 1e3 * u(rng), 1e3 * u(rng)};
    if (dot(b.v1 - b.v2, n) > 0) std::swap(b.v1, b.v2);
    const ContactLaw law{0.9, 0.9, trial % 2 ? 0.1 : 10.0};  // sliding and sticking
    const Vec3 p0 = b.m1 * b.v1 + b.m2 * b.v2, l0 = angular_momentum(b, q);
    const CollisionOutcome out = collide({&b.v1, &b.w1, 1 / b.m1, b.R}, {&b.v2, &b.w2, 1 / b.m2, b.R}, n, law, q, false);
    const Vec3 p1 = b.m1 * b.v1 + b.m2 * b.v2, l1 = angular_momentum(b, q);
    // Round-off of a few operations on O(1e-6) momenta: 1e-15 relative is loose.
    EXPECT_NEAR(norm2(p1 - p0), 0.0, 1e-30 * norm2(p0) + 1e-40);
    EXPECT_LT(std::sqrt(norm2(l1 - l0)), 1e-12 * std::sqrt(norm2(l0)) + 1e-20);
    // Normal restitution is exact whatever the tangential branch: 1e-12 relative.
    EXPECT_NEAR(out.g_n_after, -law.e_n * out.g_n_before, 1e-12 * std::abs(out.g_n_before));
  }
}

TEST(Collision, SlidingHandCase) {
  // Ball m = 1, R = 1 hitting the floor with v = (1, 0, -1), no spin; e_n = beta0 = 0.5,
  // mu = 0.1. J_n = 1.5; sticking would need |J_t| = 0.4 * 1.5 / 1.4 = 0.4286 > mu J_n
  // = 0.15, so it slides: J_t = -0.15 x; v' = (0.85, 0, 0.5); w' = -(n x J)/(q m R)
  // = (0, 0.375, 0).
  Vec3 v{1, 0, -1}, w{0, 0, 0}, dummy;
  const auto out = collide({&v, &w, 1.0, 1.0}, {nullptr, &dummy, 0.0, 0.0}, {0, 0, 1}, {0.5, 0.5, 0.1}, 0.4, false);
  EXPECT_TRUE(out.sliding);
  EXPECT_NEAR(v.x, 0.85, 1e-15);
  EXPECT_NEAR(v.z, 0.5, 1e-15);
  EXPECT_NEAR(w.y, 0.375, 1e-15);
  EXPECT_NEAR(w.x, 0.0, 1e-15);
}

TEST(Collision, StickingHandCase) {
  // Same impact with mu = 1: sticking, so the contact point's tangential velocity
  // reverses with beta0: g_t' = -0.5 g_t = -0.5; J_t = -0.4286, v'x = 0.5714,
  // w'y = -(0 - 1 * 0.4286 ... ) / 0.4 = 1.0714.
  Vec3 v{1, 0, -1}, w{0, 0, 0}, dummy;
  const auto out = collide({&v, &w, 1.0, 1.0}, {nullptr, &dummy, 0.0, 0.0}, {0, 0, 1}, {0.5, 0.5, 1.0}, 0.4, false);
  EXPECT_FALSE(out.sliding);
  EXPECT_NEAR(v.x, 1.0 - 0.6 / 1.4, 1e-15);
  EXPECT_NEAR(w.y, 0.6 / 1.4 / 0.4, 1e-14);
  const Vec3 contact_velocity = v - cross(w, Vec3{0, 0, 1});
  EXPECT_NEAR(contact_velocity.x, -0.5, 1e-14);
}

TEST(Collision, TcCollisionIsElasticAndSmooth) {
  Vec3 v{1, 0, -1}, w{0, 0, 0}, dummy;
  collide({&v, &w, 1.0, 1.0}, {nullptr, &dummy, 0.0, 0.0}, {0, 0, 1}, {0.5, 0.5, 1.0}, 0.4, true);
  EXPECT_DOUBLE_EQ(v.z, 1.0);
  EXPECT_DOUBLE_EQ(v.x, 1.0);
  EXPECT_DOUBLE_EQ(w.y, 0.0);
}


// Walton's convention: beta0 = -1 is smooth (g_t unchanged), +1 perfectly rough
// (g_t reversed). With e_n = 1 both conserve energy; beta0 = 0.95 (the scene's
// e_t = 0.95 read as beta0) loses 1 - 0.95^2 = 9.75 % of the tangential
// contact-point energy when sticking.
TEST(Collision, WaltonConventionSmoothToRough) {
  const double q = 0.4;
  for (const double beta0 : {-1.0, 1.0, 0.95, 0.0}) {
    // Ball m = 1, R = 1 on a fixed floor, v = (0.1, 0, -1): mu = 10 keeps it sticking.
    Vec3 v{0.1, 0, -1}, w{0, 0, 0}, dummy;
    const auto out = collide({&v, &w, 1.0, 1.0}, {nullptr, &dummy, 0.0, 0.0}, {0, 0, 1}, {1.0, beta0, 10.0}, q, false);
    EXPECT_FALSE(out.sliding);
    const Vec3 g_t = v - cross(w, Vec3{0, 0, 1});
    EXPECT_NEAR(g_t.x, -beta0 * 0.1, 1e-15) << beta0;
    // Hand: KE loss = (1/2) m_t (1 - beta0^2) g_t^2 with m_t = m q / (1 + q).
    const double ke = 0.5 * (norm2(v) + q * norm2(w));
    const double loss_hand = 0.5 * (q / (1 + q)) * (1 - beta0 * beta0) * 0.01;
    EXPECT_NEAR(0.5 * 1.01 - ke, loss_hand, 1e-15) << beta0;
  }
}

// The switch between sticking and sliding sits where Walton's
// beta1 = -1 + mu (1 + e_n) (1 + 1/q) |g_n| / |g_t| equals beta0 (Luding et al. 1998).
TEST(Collision, SlidingSwitchAtWaltonBeta1) {
  const double q = 0.4, e = 0.95, mu = 0.1, beta0 = 0.95;
  // |g_t| / |g_n| at the switch: mu (1 + e)(1 + 1/q) / (1 + beta0) = 0.35.
  const double ratio = mu * (1 + e) * (1 + 1 / q) / (1 + beta0);
  for (const double f : {0.999, 1.001}) {
    Vec3 v{ratio * f, 0, -1}, w{0, 0, 0}, dummy;
    const auto out = collide({&v, &w, 1.0, 1.0}, {nullptr, &dummy, 0.0, 0.0}, {0, 0, 1}, {e, beta0, mu}, q, false);
    EXPECT_EQ(out.sliding, f > 1) << f;
    // Effective beta after the collision: g_t' = -beta g_t with beta = min(beta0, beta1).
    const double beta1 = -1 + mu * (1 + e) * (1 + 1 / q) / (ratio * f);
    const Vec3 g_t = v - cross(w, Vec3{0, 0, 1});
    EXPECT_NEAR(g_t.x, -std::min(beta0, beta1) * ratio * f, 1e-14) << f;
    // Energy lost: normal (1/2) m (1 - e^2) g_n^2 plus tangential (1/2) m_t (1 - beta^2) g_t^2.
    const double b = std::min(beta0, beta1), gt = ratio * f;
    const double loss = 0.5 * (1 - e * e) + 0.5 * (q / (1 + q)) * (1 - b * b) * gt * gt;
    EXPECT_NEAR(0.5 * (1 + gt * gt) - 0.5 * (norm2(v) + q * norm2(w)), loss, 1e-14) << f;
  }
}

// A moving wall: restitution and friction act on velocities in the wall's frame.
TEST(Collision, MovingBaseAndSideWallInTheirFrame) {
  const double q = 0.4;
  // Base moving up at 0.3 m/s, ball falling at 1 m/s: in the base frame -1.3 -> +1.3 e.
  Vec3 v{0, 0, -1}, w{}, dummy;
  collide({&v, &w, 1.0, 1.0}, {nullptr, &dummy, 0.0, 0.0}, {0, 0, 1}, {0.9, 0.95, 0.1}, q, false, 0.0, {0, 0, 0.3});
  EXPECT_NEAR(v.z, 0.3 + 0.9 * 1.3, 1e-15);
  // Side wall (normal +x) of a box moving up at 1 m/s, ball at rest hitting it at
  // 1 m/s: relative tangential velocity -1 in z, so friction pushes the ball up:
  // sliding with J_t = mu J_n = 0.1 * 1.9 (sticking would need 1.95 * 0.4 / 1.4 = 0.557).
  Vec3 v2{-1, 0, 0}, w2{};
  const auto out = collide({&v2, &w2, 1.0, 1.0}, {nullptr, &dummy, 0.0, 0.0}, {1, 0, 0}, {0.9, 0.95, 0.1}, q, false,
                           0.0, {0, 0, 1.0});
  EXPECT_TRUE(out.sliding);
  EXPECT_NEAR(v2.x, 0.9, 1e-15);
  EXPECT_NEAR(v2.z, 0.19, 1e-15);
}

}  // namespace
}  // namespace shakelab::sim
