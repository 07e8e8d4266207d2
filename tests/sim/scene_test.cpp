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

}  // namespace
}  // namespace shakelab::sim
