#pragma once
// A simulation scene: the TOML file users write (sample_data/scenes/*.toml),
// validated key by key, and turned into a SystemConfig plus an initial filling.
//
// Every key with its default and unit is listed in docs/simulation.md; unknown keys
// are errors (with a suggestion), so a typo never silently falls back to a default.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "shakelab/sim/simulation.hpp"

namespace shakelab::sim {

// How the species are placed on the starting lattice: at random, in two horizontal
// layers, or side by side (glass next to the left wall x = 0, steel next to the right,
// each from the base up): the horizontally segregated state, to ask whether a state is
// held once reached, apart from whether the shaking reaches it.
enum class InitialState { kMixed, kSteelOnTop, kGlassOnTop, kSideBySide };

struct PairParams {
  double e_n = 0.95, e_t = 0.95, mu = 0.1;
};

struct Scene {
  std::int64_t seed = 1;
  double gravity_m_s2 = 9.81;
  // [particles]
  double diameter_m = 1e-3;
  double glass_density_kg_m3 = 2500.0;
  double mass_ratio = 3.06;  // steel / glass
  // [box] in particle diameters
  double length_d = 100, depth_d = 5.5, height_d = 80;
  bool periodic_y = false;
  // [drive]
  double gamma = 9.0;         // nominal 4 pi^2 A f^2 / g
  double amplitude_d = 3.0;   // A / d
  DriveShape drive_shape = DriveShape::kBiparabola;  // drive.shape = "biparabola" (default) | "sine"
  DriveMatch drive_match = DriveMatch::kAmplitude;   // drive.match = "amplitude" | "acceleration" | "velocity"
  bool match_acceleration = false;  // drive_match == kAcceleration (kept for older callers)
  // [collisions]
  PairParams glass_glass{0.95, 0.95, 0.1}, steel_steel{0.85, 0.85, 0.1}, steel_glass{0.9, 0.9, 0.1},
      wall{0.95, 0.95, 0.1};
  // Front/back walls (y = 0, D): each key not given in the scene or by --set takes
  // collisions.wall's value, so a scene without them behaves as before.
  PairParams front_back{0.95, 0.95, 0.1};
  double tc_s = 1e-5;
  // [fill]
  double glass_layers = 1.5, steel_layers = 1.5;
  double packing_fraction = 0.6;
  InitialState initial = InitialState::kMixed;
  double settle_s = 0.1;
  double initial_speed_m_s = 0.05;
  // [run]
  std::int64_t periods = 100;
  bool sweep = false;          // run.protocol = "fixed" | "sweep"
  double sweep_to_gamma = 0;   // up-sweep end
  double sweep_rate_hz_s = 0;  // df/dt
  bool sweep_return = true;    // down-sweep back to the start frequency
  // [output]
  double sample_hz = 0;        // 0: only once per period
  double frames_fps = 0;       // 0: no snapshots
  std::int64_t checkpoint_every_periods = 100;
  double field_cell_d = 2.0;

  double shake_hz() const;      // from gamma and amplitude (0 if gamma = 0)
  // "biparabola/amplitude", "biparabola/acceleration", "biparabola/velocity" or "sine".
  std::string drive_label() const;
  double amplitude_m() const { return amplitude_d * diameter_m; }
  int n_glass() const;
  int n_steel() const;
  SystemConfig system() const;  // the box as it is shaken
};

// Parses a scene from TOML text (`source` names the file in messages) and applies
// overrides "key=value" (value in TOML syntax; bare words are strings; a key without
// a section, e.g. "gamma", is accepted when its name is unique). Throws
// shakelab::Error naming the key and value. canonical_toml receives the full scene
// after overrides (every key, defaults included).
Scene parse_scene(const std::string& toml_text, const std::string& source,
                  const std::vector<std::string>& overrides = {}, std::string* canonical_toml = nullptr);
Scene load_scene(const std::string& path, const std::vector<std::string>& overrides = {},
                 std::string* canonical_toml = nullptr);
// The first key (other than run.periods and output.*) whose value differs between
// two canonical scenes, formatted "key: A vs B"; empty if they describe the same
// physics.
std::string scene_difference(const std::string& canonical_a, const std::string& canonical_b);

// Initial filling: a loose lattice (spacing 1.05 d) from the base up, species placed
// per scene.initial, random velocities of rms speed initial_speed_m_s, then settled
// for settle_s in the static box. Returns particle states for a Simulation at t = 0.
// `stop` is polled every 20 000 events while settling (a long settle of a big fill
// takes minutes); when it returns true, throws shakelab::Interrupted (issue 15).
struct FillResult {
  std::vector<Particle> particles;
  double rest_height_m = 0;   // 2 <z> over particle centres (a uniform slab's height)
  double rest_packing_fraction = 0;  // N v_p / (L D rest_height)
  std::int64_t settle_events = 0;
};
FillResult fill_and_settle(const Scene& scene, const std::function<bool()>& stop = {});

}  // namespace shakelab::sim
