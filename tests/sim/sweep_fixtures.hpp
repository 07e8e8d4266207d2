#pragma once
// A tiny sweep for tests: 2 fillings x 2 Gamma stations of a 20 d cell, a few
// periods each (about a second of CPU per task), rendered 216 px wide.
#include <filesystem>
#include <fstream>
#include <string>

namespace shakelab::test {

inline const char* kTinyScene =
    "seed = 1\n[box]\nlength_d = 20\n[drive]\ngamma = 4.0\namplitude_d = 3.0\n"
    "[fill]\nglass_layers = 1.0\nsteel_layers = 1.0\nsettle_s = 0.005\n";

inline const char* kTinySweep =
    "[sweep]\nname = \"tiny\"\nbase_scene = \"tiny_scene.toml\"\nseeds = [1]\n"
    "[[axis]]\nkey = \"F\"\nvalues = [2.0, 3.0]\n"
    "[protocol]\nkind = \"up\"\ngamma_from = 2.0\ngamma_to = 10.0\nstations = [4.0, 8.0]\n"
    "transient_periods = 2\nrecord_periods = 10\nframes_per_period = 4\n"
    "[render]\nwidth_px = 216\n";

inline std::string write_scene(const std::filesystem::path& dir) {
  const auto p = dir / "tiny_scene.toml";
  std::ofstream(p) << kTinyScene;
  return p.string();
}

inline std::string write_sweep(const std::filesystem::path& dir, const std::string& name, const std::string& text) {
  const auto p = dir / name;
  std::ofstream(p) << text;
  return p.string();
}

}  // namespace shakelab::test
