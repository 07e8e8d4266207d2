// Physics checks of the event-driven simulator: conservation, equation of state,
// homogeneous cooling, a shaken bed that never overlaps, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <optional>
#include <utility>

#include "shakelab/sim/sim.hpp"
#include "sim_test_util.hpp"
#include "test_support.hpp"

namespace shakelab::sim {
namespace {

using testing::kinetic_energy;
using testing::make_fluid;
using testing::potential_energy;

std::int64_t scaled(double n) { return static_cast<std::int64_t>(n * test::test_scale()); }

TEST(Physics, ElasticSmoothSpheresConserveEnergy) {
  // 500 elastic smooth spheres under gravity in a closed box with elastic walls.
  auto sim = make_fluid(500, 0.2, test::test_seed(11), false, {1.0, -1.0, 0.0}, QueueKind::kHeap,
                        NeighborSearch::kCells, 9.81);
  const double e0 = kinetic_energy(sim, 0) + potential_energy(sim, 0);
  const std::int64_t events = scaled(1e6);
  sim.run_until(kInf, events);
  const double t = sim.time();
  const double e1 = kinetic_energy(sim, t) + potential_energy(sim, t);
  std::printf("energy drift after %lld events: %.3g relative\n", static_cast<long long>(sim.stats().events),
              std::abs(e1 - e0) / e0);
  // Each collision conserves energy to a few ulps (1e-16); a random walk over 1e6
  // events gives ~1e-13. 1e-9 (the bar) leaves room but catches any
  // systematic leak (a wrong impulse, a lost or doubled collision).
  EXPECT_LT(std::abs(e1 - e0) / e0, 1e-9);
  EXPECT_GE(sim.stats().events, events);
  EXPECT_EQ(sim.check_state(t, 1e-12).overlapping_pairs, 0);
}

TEST(Physics, CarnahanStarlingPressureAtPhi03) {
  // Elastic hard spheres at packing fraction 0.3, periodic: Z = PV/(NkT) from the
  // collisional virial, Z = 1 + sum(r_ij . J_i) / (3 N kT tau), kT = 2 KE / (3 N).
  const int n = 2000;
  auto sim = make_fluid(n, 0.3, test::test_seed(12), true);
  sim.run_until(kInf, 400000);  // melt the lattice (~200 collisions per particle)
  const double t0 = sim.time();
  const double w0 = sim.stats().pair_virial_J;
  sim.run_until(kInf, scaled(2.4e6));
  const double tau = sim.time() - t0;
  const double ke = kinetic_energy(sim, sim.time());
  const double z = 1.0 + (sim.stats().pair_virial_J - w0) / (2.0 * tau * ke);
  const double eta = 0.3;
  const double z_cs = (1 + eta + eta * eta - eta * eta * eta) / std::pow(1 - eta, 3);
  std::printf("Z = %.4f, Carnahan-Starling %.4f (%.2f %%)\n", z, z_cs, 100 * (z / z_cs - 1));
  // CS is within ~0.1 % of simulation data at 0.3 and finite-size effects at N =
  // 2000 are ~0.1 %; the virial's statistical error over ~1e6 collisions is ~0.2 %
  // (0.4 % at the sanitizer scale). 1 % is the bar.
  EXPECT_NEAR(z / z_cs, 1.0, 0.01);
}

TEST(Physics, HaffLawWithEnskogTime) {
  // Inelastic smooth spheres (e = 0.9), no gravity, periodic box: T(t) = T0 / (1 +
  // t/t0)^2 with t0 = 6 / ((1 - e^2) omega_E), omega_E = 4 n sigma^2 chi sqrt(pi T0/m)
  // the Enskog collision frequency, chi = (1 - eta/2) / (1 - eta)^3.
  const int n = 4000;
  const double eta = 0.2, e = 0.9;
  auto sim = make_fluid(n, eta, test::test_seed(13), true);
  sim.run_until(kInf, 200000);  // equilibrate elastically (Maxwellian)
  sim.set_pair_law(0, 0, {e, -1.0, 0.0});
  sim.set_pair_law(1, 1, {e, -1.0, 0.0});
  sim.set_pair_law(0, 1, {e, -1.0, 0.0});
  const double ts = sim.time();
  const double m = 1e-6, sigma = 1e-3;
  const double T0 = 2.0 * kinetic_energy(sim, ts) / (3.0 * n);
  const double L = sim.config().length_m;
  const double density = n / (L * L * L);
  const double chi = (1 - eta / 2) / std::pow(1 - eta, 3);
  const double omega = 4 * density * sigma * sigma * chi * std::sqrt(kPi * T0 / m);
  const double t0 = 6.0 / ((1 - e * e) * omega);
  // Fit sqrt(T0/T) - 1 = t / t0 through the origin over 0 < t <= 1.5 t0 (T falls 6x).
  double sxy = 0, sxx = 0;
  for (int k = 1; k <= 30; ++k) {
    const double t = 1.5 * t0 * k / 30;
    sim.run_until(ts + t);
    const double T = 2.0 * kinetic_energy(sim, ts + t) / (3.0 * n);
    const double y = std::sqrt(T0 / T) - 1;
    sxy += t * y;
    sxx += t * t;
  }
  const double t0_fit = sxx / sxy;
  std::printf("Haff t0: fitted %.5g s, Enskog %.5g s (%.2f %%)\n", t0_fit, t0, 100 * (t0_fit / t0 - 1));
  // Sources of difference: the homogeneous cooling state is not Maxwellian (Sonine
  // a2 ~ 0.01 at e = 0.9 changes the cooling rate by < 1 %), Enskog's molecular
  // chaos at eta = 0.2 (~1 %), and T fluctuations of a 4000-particle system (~1 %).
  EXPECT_NEAR(t0_fit / t0, 1.0, 0.04);
}

Scene small_bed_scene() {
  Scene s;
  s.length_d = 40;
  s.glass_layers = 1.5;
  s.steel_layers = 1.5;
  s.gamma = 9;
  s.settle_s = 0.02;
  return s;
}

TEST(Physics, ShakenBedNeverOverlaps) {
  // The study's default bed (F = 3, Gamma = 9, ~1900 spheres) for 1e6 events.
  Scene s;
  s.settle_s = 0.02;
  const FillResult fill = fill_and_settle(s);
  Simulation sim(s.system());
  for (const auto& p : fill.particles) sim.add_particle(p.r, p.v, p.w, p.species);
  sim.start(0.0);
  const std::int64_t events = scaled(1e6);
  std::int64_t done = 0;
  double worst = 0;
  while (done < events) {
    sim.run_until(kInf, events / 10);
    done += events / 10;
    const StateCheck c = sim.check_state(sim.time(), 1e-9 * s.diameter_m);
    worst = std::max(worst, c.max_overlap_m);
    // 1e-9 d: round-off in positions is ~1e-16 relative (1e-19 m here); the stable
    // event detection never lets it grow, so anything above a nanometre-scale
    // residue would be a real leak.
    ASSERT_EQ(c.overlapping_pairs, 0) << "at t = " << sim.time();
    ASSERT_EQ(c.wall_violations, 0) << "at t = " << sim.time();
  }
  std::printf("shaken bed: %d spheres, %lld events to t = %.4f s (%.2f periods), deepest overlap %.3g m, "
              "TC fraction %.3g\n",
              sim.size(), static_cast<long long>(sim.stats().events), sim.time(), sim.time() * s.shake_hz(), worst,
              static_cast<double>(sim.stats().tc_collisions) /
                  static_cast<double>(sim.stats().pair_collisions + sim.stats().wall_collisions));
}

TEST(Physics, RunsAreDeterministic) {
  const Scene s = small_bed_scene();
  auto run = [&] {
    const FillResult fill = fill_and_settle(s);
    Simulation sim(s.system());
    for (const auto& p : fill.particles) sim.add_particle(p.r, p.v, p.w, p.species);
    sim.start(0.0);
    sim.run_until(2.0 / s.shake_hz());
    return sim.state();
  };
  const auto a = run(), b = run();
  ASSERT_EQ(a.particles.size(), b.particles.size());
  for (std::size_t i = 0; i < a.particles.size(); ++i) {
    EXPECT_EQ(a.particles[i].r.x, b.particles[i].r.x);
    EXPECT_EQ(a.particles[i].r.z, b.particles[i].r.z);
    EXPECT_EQ(a.particles[i].v.z, b.particles[i].v.z);
    EXPECT_EQ(a.particles[i].w.y, b.particles[i].w.y);
  }
  EXPECT_EQ(a.stats.events, b.stats.events);
}


// The energy budget: over any stretch, the change of the particles' mechanical energy
// equals the moving box's work minus the collision losses (both drives).
TEST(Physics, EnergyBudgetCloses) {
  for (const DriveShape shape : {DriveShape::kBiparabola, DriveShape::kSine}) {
    Scene s = small_bed_scene();
    s.drive_shape = shape;
    const FillResult fill = fill_and_settle(s);
    Simulation sim(s.system());
    for (const auto& p : fill.particles) sim.add_particle(p.r, p.v, p.w, p.species);
    sim.start(0.0);
    const double T = 1 / s.shake_hz();
    sim.run_until(2 * T);  // past the start-up
    const Stats a = sim.stats();
    const double e0 = kinetic_energy(sim, sim.time()) + potential_energy(sim, sim.time());
    sim.run_until(sim.time() + (test::test_scale() < 1 ? 1 : 3) * T);
    const Stats b = sim.stats();
    const double e1 = kinetic_energy(sim, sim.time()) + potential_energy(sim, sim.time());
    const double work = b.base_work_J - a.base_work_J;
    const double loss = (b.wall_loss_J + b.pair_loss_J) - (a.wall_loss_J + a.pair_loss_J);
    std::printf("%s: work %.4g J, losses %.4g J (walls %.3g), dE %.4g J per %.0f periods\n",
                shape == DriveShape::kSine ? "sine" : "bi-parabola", work, loss, b.wall_loss_J - a.wall_loss_J,
                e1 - e0, (sim.time() - 2 * T) / T);
    EXPECT_GT(work, 0);
    EXPECT_GT(loss, 0);
    // Sums of ~1e6 terms of ~1e-9 J each with relative round-off 1e-16, plus the
    // potential energy's m g z at z ~ 1e-3 m: 1e-9 of the work is generous.
    EXPECT_NEAR(e1 - e0, work - loss, 1e-9 * work);
  }
}

// The front/back walls (y = 0, D) have their own contact law when one is set
// (scene keys collisions.front_back.*), and the other walls keep wall_law; unset,
// every wall uses wall_law. Hand values: a sphere at rest in spin hits a wall head-on
// at speed 2 with a tangential speed 1 (no gravity, no drive).
TEST(Physics, FrontBackWallsHaveTheirOwnLaw) {
  const ContactLaw side{0.9, 0.95, 0.1}, front_back{0.5, 0.95, 0.3};
  // One collision of one sphere moving with velocity v from the box centre; returns
  // the velocity after the first wall collision and which wall it was.
  const auto first_wall_hit = [](const std::optional<ContactLaw>& fb, const ContactLaw& wall, Vec3 v) {
    SystemConfig c;
    c.gravity_m_s2 = 0;
    c.wall_law = wall;
    c.front_back_law = fb;
    Simulation sim(c);
    sim.add_particle({c.length_m / 2, c.depth_m / 2, c.height_m / 2}, v, {0, 0, 0}, 0);
    int which = 0;
    sim.on_collision = [&](const CollisionRecord& r) { which = r.j; };
    sim.start(0.0);
    while (sim.stats().wall_collisions == 0) sim.step();
    return std::pair{sim.particle(0).v, -1 - which};
  };
  // Front wall y = 0 (normal +y), g_n = -2, g_t = (1, 0, 0): J_n = m (1 + e) 2.
  // Sticking would need J_t = m q (1 + beta0) / (1 + q) |g_t| = 0.557 m; mu J_n =
  // 0.3 * 1.5 * 2 m = 0.9 m > 0.557 m, so it sticks: v_x' = 1 - 0.557 = 0.443.
  // With the side law (e = 0.9, mu = 0.1): mu J_n = 0.38 m < 0.557 m, so it slides: v_x' = 0.62.
  const double q = 0.4, stick = q * (1 + 0.95) / (1 + q);
  {
    const auto [v, wall] = first_wall_hit(front_back, side, {1, -2, 0});
    EXPECT_EQ(wall, kWallY0);
    EXPECT_NEAR(v.y, 0.5 * 2, 1e-12);
    EXPECT_NEAR(v.x, 1 - stick, 1e-12);
  }
  {  // Unset: the front wall follows wall_law.
    const auto [v, wall] = first_wall_hit(std::nullopt, side, {1, -2, 0});
    EXPECT_EQ(wall, kWallY0);
    EXPECT_NEAR(v.y, 0.9 * 2, 1e-12);
    EXPECT_NEAR(v.x, 1 - 0.1 * 1.9 * 2, 1e-12);
  }
  {  // Back wall y = D as the front one.
    const auto [v, wall] = first_wall_hit(front_back, side, {1, 2, 0});
    EXPECT_EQ(wall, kWallY1);
    EXPECT_NEAR(v.y, -0.5 * 2, 1e-12);
  }
  {  // A side wall (x = 0) keeps wall_law although a front/back law is set: e = 0.9,
     // sliding with mu = 0.1 on g_t = (0, 0, 1) (|J_t| 0.38 m < 0.557 m).
    const auto [v, wall] = first_wall_hit(front_back, side, {-2, 0, 1});
    EXPECT_EQ(wall, kWallX0);
    EXPECT_NEAR(v.x, 0.9 * 2, 1e-12);
    EXPECT_NEAR(v.z, 1 - 0.1 * 1.9 * 2, 1e-12);
  }
  {  // The base too (no drive: a fixed plane at z = 0).
    const auto [v, wall] = first_wall_hit(front_back, side, {0, 0, -2});
    EXPECT_EQ(wall, kBase);
    EXPECT_NEAR(v.z, 0.9 * 2, 1e-12);
  }
}

}  // namespace
}  // namespace shakelab::sim
