#pragma once
// The rough-sphere collision rule (Walton & Braun 1986; Luding et al., Phys. Rev.
// E 58, 3416, 1998): normal restitution e_n, tangential restitution beta0 capped
// by Coulomb friction mu.
//
// With g the velocity of body 1's contact point relative to body 2's, n the unit
// normal from 2 to 1 and g_n = g.n < 0 (approaching), the impulse on body 1 is
//   J_n = -m* (1 + e_n) g_n n,
//   J_t = -m* q (1 + beta0) / (1 + q) g_t          (sticking: g_t' = -beta0 g_t)
// unless |J_t| > mu |J_n|, when the contact slides and J_t = -mu |J_n| g_t/|g_t|.
// m* = 1/(1/m1 + 1/m2) (a wall has 1/m = 0 and does not rotate), q = I/(m R^2)
// = 2/5 for solid spheres. Momentum and angular momentum about the contact point
// are conserved exactly; energy is lost unless e_n = 1 and (mu = 0 or beta0 = +-1
// while sticking).
#include "shakelab/sim/dynamics.hpp"

namespace shakelab::sim {

struct ContactLaw {
  double e_n = 1.0;     // normal restitution, (0, 1]
  double beta0 = -1.0;  // tangential restitution, [-1, 1]; -1 = smooth
  double mu = 0.0;      // Coulomb friction coefficient, >= 0
};

// One body taking part in a collision. For a wall: inv_mass = 0, radius = 0,
// v = the wall's velocity, w unused.
struct Body {
  Vec3* v = nullptr;
  Vec3* w = nullptr;
  double inv_mass = 0.0;
  double radius = 0.0;
};

struct CollisionOutcome {
  Vec3 impulse;          // on body 1 (N s)
  double g_n_before = 0; // normal relative speed before (m/s, < 0 approaching)
  double g_n_after = 0;
  bool sliding = false;
};

// Applies the rule in place. elastic: the TC model's elastic collision (e_n = 1, no
// tangential impulse). min_separation_speed: the normal relative speed after the
// collision is raised to at least this value (0 = off; see Simulation's resting
// contacts). q: moment of inertia factor I/(m R^2).
CollisionOutcome collide(Body b1, Body b2, Vec3 n, const ContactLaw& law, double q,
                         bool elastic, double min_separation_speed = 0.0, Vec3 wall_velocity = {});

}  // namespace shakelab::sim
