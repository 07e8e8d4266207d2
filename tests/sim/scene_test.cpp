// Scene loading: TOML text and files, overrides, the canonical scene, and errors that
// name the key.
#include "shakelab/sim/scene.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "shakelab/vision/error.hpp"

namespace shakelab::sim {
namespace {

TEST(Scene, SampleSceneLoadsWithItsDrive) {
  std::string canonical;
  const Scene s = load_scene(std::string(SHAKELAB_SOURCE_DIR) + "/sample_data/scenes/wave_gas.toml", {}, &canonical);
  EXPECT_EQ(s.gamma, 9.0);
  EXPECT_EQ(s.amplitude_d, 3.0);
  // Gamma = 4 pi^2 A f^2 / g with A = 3 mm: f = sqrt(9 g / A) / 2 pi = 27.3 Hz.
  EXPECT_NEAR(s.shake_hz(), std::sqrt(9 * s.gravity_m_s2 / s.amplitude_m()) / (2 * std::numbers::pi), 1e-9);
  EXPECT_NEAR(s.shake_hz(), 27.3, 0.05);
  EXPECT_EQ(s.periods, 400);
  EXPECT_FALSE(canonical.empty());
  // The canonical text is itself a scene describing the same physics.
  const Scene again = parse_scene(canonical, "canonical");
  EXPECT_EQ(again.gamma, s.gamma);
  EXPECT_EQ(again.glass_layers, s.glass_layers);
  EXPECT_TRUE(scene_difference(canonical, canonical).empty());
}

// docs/fidelity.md section 17: the F = 5 complete-UW run (f5_a5_bp_1500) was made from
// wave_gas.toml with overrides, on the default bi-parabola; the scene written for it must be that
// same physics (A = 5 d: f = 21.15 Hz).
TEST(Scene, WaveF5SceneIsTheFidelityRun) {
  const std::string dir = std::string(SHAKELAB_SOURCE_DIR) + "/sample_data/scenes/";
  std::string f5, gas;
  const Scene s = load_scene(dir + "wave_f5.toml", {}, &f5);
  load_scene(dir + "wave_gas.toml", {"drive.amplitude_d=5", "fill.glass_layers=2.5", "fill.steel_layers=2.5"}, &gas);
  EXPECT_EQ(s.drive_shape, DriveShape::kBiparabola);
  EXPECT_EQ(s.amplitude_d, 5.0);
  EXPECT_EQ(s.glass_layers + s.steel_layers, 5.0);
  // f = sqrt(Gamma g / A) / 2 pi with Gamma = 9, A = 5 mm.
  EXPECT_NEAR(s.shake_hz(), 21.15, 0.01);
  EXPECT_EQ(s.periods, 1500);
  EXPECT_TRUE(scene_difference(gas, f5).empty()) << scene_difference(gas, f5);
}

// docs/fidelity.md sections 18.1 and 19: the 200 d cell's UW beside a gas (f3_a5_bpacc_L200_3000)
// was made from wave_gas.toml with overrides on the bi-parabola matched in acceleration; the scene
// written for it must be that same physics (A = 5 d: f = 21.15 Hz, peak acceleration 9 g).
TEST(Scene, WaveGas200dSceneIsTheFidelityRun) {
  const std::string dir = std::string(SHAKELAB_SOURCE_DIR) + "/sample_data/scenes/";
  std::string l200, gas;
  const Scene s = load_scene(dir + "wave_gas_200d.toml", {}, &l200);
  load_scene(dir + "wave_gas.toml",
             {"drive.amplitude_d=5", "drive.match=acceleration", "box.length_d=200"}, &gas);
  EXPECT_EQ(s.drive_shape, DriveShape::kBiparabola);
  EXPECT_EQ(s.amplitude_d, 5.0);
  EXPECT_EQ(s.length_d, 200.0);
  EXPECT_EQ(s.drive_match, DriveMatch::kAcceleration);
  EXPECT_NEAR(s.shake_hz(), 21.15, 0.01);
  EXPECT_EQ(s.periods, 3000);
  EXPECT_TRUE(scene_difference(gas, l200).empty()) << scene_difference(gas, l200);
}

// The complete Leidenfrost state of docs/fidelity.md section 20 (`patterns`: LS over 98 %
// after 400 periods) is leidenfrost.toml's bed on the acceleration-matched drive at A = 1 d.
TEST(Scene, LeidenfrostCompleteSceneIsTheFidelityRun) {
  const std::string dir = std::string(SHAKELAB_SOURCE_DIR) + "/sample_data/scenes/";
  std::string complete, ls;
  const Scene s = load_scene(dir + "leidenfrost_complete.toml", {}, &complete);
  load_scene(dir + "leidenfrost.toml", {"drive.amplitude_d=1", "drive.match=acceleration"}, &ls);
  EXPECT_EQ(s.drive_shape, DriveShape::kBiparabola);
  EXPECT_EQ(s.amplitude_d, 1.0);
  EXPECT_EQ(s.drive_match, DriveMatch::kAcceleration);
  EXPECT_NEAR(s.shake_hz(), 111.47, 0.01);
  EXPECT_EQ(s.periods, 400);
  EXPECT_TRUE(scene_difference(ls, complete).empty()) << scene_difference(ls, complete);
}

TEST(Scene, OverridesApplyAndShowInTheDifference) {
  std::string a, b;
  parse_scene("[drive]\ngamma = 9.0\n", "a.toml", {}, &a);
  const Scene s = parse_scene("[drive]\ngamma = 9.0\n", "b.toml", {"gamma=12", "run.periods=5"}, &b);
  EXPECT_EQ(s.gamma, 12.0);
  EXPECT_EQ(s.periods, 5);
  const std::string d = scene_difference(a, b);
  EXPECT_NE(d.find("gamma"), std::string::npos) << d;  // run.periods is not physics
}

TEST(Scene, UnknownKeyIsAnErrorNamingIt) {
  try {
    parse_scene("[drive]\ngama = 9.0\n", "typo.toml");
    FAIL() << "accepted an unknown key";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("gama"), std::string::npos) << m;
    EXPECT_NE(m.find("typo.toml"), std::string::npos) << m;
  }
}

TEST(Scene, InitialStateIsReadAndAnUnknownOneIsAnErrorListingTheChoices) {
  EXPECT_EQ(parse_scene("", "s.toml", {"fill.initial=side_by_side"}).initial, InitialState::kSideBySide);
  EXPECT_EQ(parse_scene("", "s.toml", {"fill.initial=glass_on_top"}).initial, InitialState::kGlassOnTop);
  try {
    parse_scene("[fill]\ninitial = \"left_right\"\n", "init.toml");
    FAIL() << "accepted an unknown initial state";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("fill.initial"), std::string::npos) << m;
    EXPECT_NE(m.find("left_right"), std::string::npos) << m;
    EXPECT_NE(m.find("side_by_side"), std::string::npos) << m;
  }
}

// collisions.front_back.* follow collisions.wall unless given (the study states one
// law for every wall); given, they apply to the front/back walls only, and scenes
// stored before the keys existed still match their resumed runs.
TEST(Scene, FrontBackWallsFollowTheWallUnlessGiven) {
  std::string a, b;
  const Scene s = parse_scene("[collisions.wall]\nmu = 0.3\ne_n = 0.8\n", "a.toml", {}, &a);
  EXPECT_EQ(s.front_back.mu, 0.3);
  EXPECT_EQ(s.front_back.e_n, 0.8);
  EXPECT_EQ(s.front_back.e_t, 0.95);
  ASSERT_TRUE(s.system().front_back_law.has_value());
  EXPECT_EQ(s.system().front_back_law->mu, 0.3);
  const Scene t = parse_scene("[collisions.wall]\nmu = 0.3\ne_n = 0.8\n", "b.toml", {"collisions.front_back.mu=0.5"}, &b);
  EXPECT_EQ(t.front_back.mu, 0.5);
  EXPECT_EQ(t.front_back.e_n, 0.8);  // not given: still the wall's
  EXPECT_EQ(t.wall.mu, 0.3);
  EXPECT_EQ(scene_difference(a, b), "collisions.front_back.mu: 0.3 vs 0.5");
  // A --set of the wall moves the front/back walls with it.
  const Scene u = parse_scene("", "c.toml", {"collisions.wall.mu=0.2"});
  EXPECT_EQ(u.front_back.mu, 0.2);
  // A canonical scene without the front_back table (written before it existed)
  // describes the same physics as today's with the wall's values there.
  std::string old_canon = a;
  const auto at = old_canon.find("[collisions.front_back]");
  ASSERT_NE(at, std::string::npos) << a;
  const auto end = old_canon.find("\n\n", at);
  old_canon.erase(at, end == std::string::npos ? std::string::npos : end - at);
  EXPECT_EQ(old_canon.find("front_back"), std::string::npos) << old_canon;
  EXPECT_EQ(scene_difference(old_canon, a), "");
  EXPECT_NE(scene_difference(old_canon, b), "");
  EXPECT_THROW(parse_scene("", "d.toml", {"collisions.front_back.mu=-1"}), Error);
}

}  // namespace
}  // namespace shakelab::sim
