#pragma once
// Small simulation files in the layout of the simulator contract (docs/formats.md,
// "Simulation"), written with vision::H5Writer, for the renderer's tests and
// benchmark. The particles are not physical: random positions at fixed heights above
// the moving base, jittered sideways from frame to frame. That is all the renderer
// needs: known positions and a known base.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "shakelab/sim/sim_file.hpp"

namespace shakelab::test {

struct SimSpec {
  double diameter_m = 1e-3;
  double length_d = 100;  // L in diameters
  double depth_d = 1.2;   // D
  double height_d = 30;   // H
  double shake_hz = 30;
  double gamma = 9;       // A = gamma g / (2 pi f)^2
  double fps = 1000;
  int frames = 10;
  int particles = 300;
  double steel_fraction = 0.5;
  double min_height_d = 1.5, max_height_d = 12;  // centre heights above the base
  double jitter_d = 0.05;                         // sideways step per frame (s.d.)
  std::uint64_t seed = 1;
  bool snapshots = true;
  std::string scene_toml = "# hand-made test file\n[fill]\npacking_fraction = 0.5\n";
  double amplitude_m() const {
    return gamma * 9.81 / std::pow(2 * std::numbers::pi * shake_hz, 2);
  }
};

struct SimData {
  std::vector<std::uint8_t> species;
  std::vector<double> time_s, box_z_m;
  std::vector<float> position_m;  // [frames, n, 3]
};

inline SimData make_sim_data(const SimSpec& s) {
  SimData out;
  std::mt19937_64 rng(s.seed);
  const double d = s.diameter_m, r = 0.5 * d, L = s.length_d * d, D = s.depth_d * d;
  std::uniform_real_distribution<double> ux(r, L - r), uy(r, std::max(r, D - r)),
      uh(s.min_height_d * d, s.max_height_d * d), u01(0, 1);
  std::normal_distribution<double> step(0.0, s.jitter_d * d);
  const auto n = static_cast<std::size_t>(s.particles);
  std::vector<double> x(n), y(n), h(n);
  out.species.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = ux(rng), y[i] = uy(rng), h[i] = uh(rng);
    out.species[i] = u01(rng) < s.steel_fraction ? 1 : 0;
  }
  const double A = s.amplitude_m();
  for (int f = 0; f < s.frames; ++f) {
    const double t = f / s.fps;
    const double zb = A * std::sin(2 * std::numbers::pi * s.shake_hz * t);
    out.time_s.push_back(t);
    out.box_z_m.push_back(zb);
    for (std::size_t i = 0; i < n; ++i) {
      if (f > 0) x[i] = std::clamp(x[i] + step(rng), r, L - r);
      out.position_m.push_back(static_cast<float>(x[i]));
      out.position_m.push_back(static_cast<float>(y[i]));
      out.position_m.push_back(static_cast<float>(zb + h[i]));
    }
  }
  return out;
}

// A bed-like kinematic state for pictures and benchmarks (still not physics): on the
// right (wave_fraction of the cell), columns of bed_rows spheres sitting on the base
// whose spacing follows a period-2 standing wave h(x, t) ~ cos(k x) cos(pi f t); on the
// left, `gas` spheres flying ballistically, reflected by the walls, the lid and the
// moving base. Species alternate at random (steel_fraction).
struct BedSpec {
  SimSpec box;              // geometry, drive, rate, frames, seed (particles ignored)
  double wave_fraction = 0.5;
  int bed_rows = 6;
  double wave_length_d = 25;
  int gas = 150;
  double gas_speed_m_s = 0.3;
};

inline SimData make_bed_data(const BedSpec& b) {
  const SimSpec& s = b.box;
  SimData out;
  std::mt19937_64 rng(s.seed);
  std::uniform_real_distribution<double> u01(0, 1);
  const double d = s.diameter_m, r = 0.5 * d, L = s.length_d * d, D = s.depth_d * d, H = s.height_d * d;
  const double x_wave = L * (1 - b.wave_fraction);
  const int columns = static_cast<int>(std::floor((L - x_wave) / d));
  const int bed = columns * b.bed_rows;
  const int n = bed + b.gas;
  out.species.resize(static_cast<std::size_t>(n));
  for (auto& sp : out.species) sp = u01(rng) < s.steel_fraction ? 1 : 0;
  std::vector<double> y(static_cast<std::size_t>(n));
  for (auto& v : y) v = r + u01(rng) * std::max(0.0, D - d);
  struct Gas { double x, z, vx, vz; };
  std::vector<Gas> gas(static_cast<std::size_t>(b.gas));
  for (auto& g : gas) {
    const double a = 2 * std::numbers::pi * u01(rng);
    g = {r + u01(rng) * (x_wave - d), r + 2 * d + u01(rng) * (0.6 * H), b.gas_speed_m_s * std::cos(a),
         b.gas_speed_m_s * std::sin(a)};
  }
  const double A = s.amplitude_m(), w = 2 * std::numbers::pi * s.shake_hz, k = 2 * std::numbers::pi / (b.wave_length_d * d);
  const double dt = 1.0 / s.fps;
  for (int f = 0; f < s.frames; ++f) {
    const double t = f * dt, zb = A * std::sin(w * t);
    out.time_s.push_back(t);
    out.box_z_m.push_back(zb);
    const double wave = std::cos(0.5 * w * t);
    for (int c = 0; c < columns; ++c) {
      const double x = x_wave + r + c * d;
      const double spacing = 0.87 * d * (1.0 + 0.4 * (1.0 + std::cos(k * (x - x_wave)) * wave));
      for (int j = 0; j < b.bed_rows; ++j) {
        const std::size_t i = static_cast<std::size_t>(c * b.bed_rows + j);
        out.position_m.push_back(static_cast<float>(std::min(L - r, x + ((j % 2) ? 0.5 * r : 0.0))));
        out.position_m.push_back(static_cast<float>(y[i]));
        out.position_m.push_back(static_cast<float>(zb + r + j * spacing));
      }
    }
    for (std::size_t g = 0; g < gas.size(); ++g) {
      auto& p = gas[g];
      if (f > 0) {
        p.x += p.vx * dt;
        p.z += p.vz * dt;
        if (p.x < r) p.x = 2 * r - p.x, p.vx = std::fabs(p.vx);
        if (p.x > x_wave - r) p.x = 2 * (x_wave - r) - p.x, p.vx = -std::fabs(p.vx);
        if (p.z > H - r) p.z = 2 * (H - r) - p.z, p.vz = -std::fabs(p.vz);
        if (p.z < r) p.z = 2 * r - p.z, p.vz = std::fabs(p.vz);
      }
      out.position_m.push_back(static_cast<float>(p.x));
      out.position_m.push_back(static_cast<float>(y[static_cast<std::size_t>(bed) + g]));
      out.position_m.push_back(static_cast<float>(zb + p.z));
    }
  }
  return out;
}

// Through the library's one writer (sim::SimFileWriter), so these files have the
// layout `shakelab simulate` writes.
inline void write_sim_file(const std::string& path, const SimSpec& s, const SimData& data) {
  sim::SimFileWriter w(path, {"test: make_sim_file.hpp", "", 0.0});
  sim::SimHeader h;
  h.particle_diameter_m = s.diameter_m;
  h.box_length_m = s.length_d * s.diameter_m;
  h.box_depth_m = s.depth_d * s.diameter_m;
  h.box_height_m = s.height_d * s.diameter_m;
  h.shake_hz = s.shake_hz;
  h.amplitude_m = s.amplitude_m();
  h.gamma = s.gamma;
  h.gravity_m_s2 = 9.81;
  h.periodic_y = false;
  h.seed = static_cast<std::int64_t>(s.seed);
  h.scene_toml = s.scene_toml;
  w.write_header(h, data.species);
  if (s.snapshots) {
    const std::size_t n = data.species.size();
    w.begin_snapshots(static_cast<std::int64_t>(n), s.fps, 0, {true, true});
    const std::vector<float> zeros(n * 3, 0.0f);
    for (std::size_t f = 0; f < data.time_s.size(); ++f)
      w.append_snapshot(data.time_s[f], data.box_z_m[f], data.position_m.data() + f * n * 3, zeros.data(), zeros.data());
  }
  w.close();
}

inline SimData write_sim_file(const std::string& path, const SimSpec& s) {
  SimData d = make_sim_data(s);
  write_sim_file(path, s, d);
  return d;
}

}  // namespace shakelab::test
