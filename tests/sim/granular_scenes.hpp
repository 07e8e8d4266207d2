#pragma once
// Manufactured granular scenes for the temporal-symmetry tests (issue 16): grains
// whose motion is prescribed (not simulated) so that the class of every part of the
// cell is known by construction, written as simulation files in the contract layout
// (make_sim_file.hpp) so that the renderer draws them and the particle truth reads
// them, exactly as for a real run.
//
// Every grain has a rest place in a loose random pile (x uniform, depth uniform,
// layer by layer), and a rearrangement jitter: an Ornstein-Uhlenbeck walk of s.d.
// jitter_d diameters and correlation time one drive period in x and z, so that the
// grain-scale picture never repeats exactly, as in a real bed. On top of that, per
// part of the cell:
//   bounce: the whole bed flies as a completely inelastic ball on the base (it
//           leaves the base when the base's downward acceleration exceeds g, flies
//           ballistically, lands and stays): period 1 for Gamma < 3.7 (Mehta & Luck
//           1990: the inelastic bouncing ball doubles its period at Gamma ~ 3.72);
//   wave:   a standing f/2 wave: each grain at x is lifted by
//           max(0, a cos(k x) cos(pi f t + pi/4)) above its rest place (alternate
//           halves of a wavelength are thrown up in alternate periods);
//   gas:    grains in ballistic flight under gravity, reflected elastically by the
//           walls, the lid and the base (in the box frame).
// A scene can also carry a sparse gas over the whole cell (gas_above grains, between
// gas_above_min_d and the lid).
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "make_sim_file.hpp"

namespace shakelab::test {

enum class GranularPart { kBounce, kWave, kGas };

struct GranularScene {
  SimSpec box;                   // geometry, drive (gamma, f), fps, frames, seed
  GranularPart left = GranularPart::kWave, right = GranularPart::kWave;
  double split_d = 0;            // the left part is x < split_d (0: the whole cell is `right`)
  double layers = 3;             // bed thickness in layers
  double jitter_d = 0.15;        // rearrangement jitter, s.d. in diameters
  double wave_amplitude_d = 3;   // a
  double wave_length_d = 40;     // 2 pi / k
  int gas_above = 0;             // sparse gas over the whole cell
  double gas_above_min_d = 10;
  double gas_speed_m_s = 0.4;
};

namespace detail {

// The completely inelastic bouncing ball: lift above the base, per frame.
inline std::vector<double> inelastic_lift(const SimSpec& s, int frames) {
  const double w = 2 * std::numbers::pi * s.shake_hz, A = s.amplitude_m(), g = 9.81;
  const int sub = 50;  // integration steps per frame
  const double dt = 1.0 / (s.fps * sub);
  std::vector<double> lift(static_cast<std::size_t>(frames));
  // Absolute height and velocity of the bed; on the base while `on`.
  double z = 0, v = A * w, t = 0;
  bool on = true;
  for (int f = 0; f < frames; ++f) {
    for (int k = 0; k < sub; ++k, t += dt) {
      const double zb = A * std::sin(w * t), vb = A * w * std::cos(w * t), ab = -A * w * w * std::sin(w * t);
      if (on) {
        z = zb, v = vb;
        if (ab < -g) on = false;  // the base pulls away faster than gravity
      } else {
        v -= g * dt;
        z += v * dt;
        if (z <= zb) on = true, z = zb, v = vb;
      }
    }
    lift[static_cast<std::size_t>(f)] = std::max(0.0, z - A * std::sin(w * t));
  }
  return lift;
}

}  // namespace detail

inline SimData make_granular_data(const GranularScene& sc) {
  const SimSpec& s = sc.box;
  SimData out;
  std::mt19937_64 rng(s.seed);
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> n01(0, 1);
  const double d = s.diameter_m, r = 0.5 * d, L = s.length_d * d, D = s.depth_d * d, H = s.height_d * d;
  const double split = sc.split_d * d;
  auto part_at = [&](double x) { return x < split ? sc.left : sc.right; };
  // Bed grains: per unit length of the cell, layers x (depth / d) x (L / d) grains
  // at packing ~0.6 of the cube lattice.
  const int bed = static_cast<int>(std::lround(0.6 * sc.layers * (L / d) * std::max(1.0, D / d)));
  struct Grain { double x0, y, z0, jx = 0, jz = 0, x, z, vx, vz, xmin, xmax; bool gas; };
  std::vector<Grain> gr;
  for (int i = 0; i < bed; ++i) {
    Grain g{};
    g.x0 = r + u01(rng) * (L - d);
    g.y = r + u01(rng) * std::max(0.0, D - d);
    g.z0 = r + u01(rng) * (sc.layers - 1) * d;
    g.gas = part_at(g.x0) == GranularPart::kGas;
    // A gas part's grains stay in it (reflected at the split as at a wall).
    g.xmin = g.x0 < split ? r : std::max(r, split + r);
    g.xmax = g.x0 < split ? std::max(r, split - r) : L - r;
    if (g.gas) {
      // A gas part holds the same grains, spread over the height.
      const double a = 2 * std::numbers::pi * u01(rng);
      g.x = g.x0, g.z = r + u01(rng) * (0.7 * H);
      g.vx = sc.gas_speed_m_s * std::cos(a), g.vz = sc.gas_speed_m_s * std::sin(a);
    }
    gr.push_back(g);
  }
  for (int i = 0; i < sc.gas_above; ++i) {
    Grain g{};
    const double a = 2 * std::numbers::pi * u01(rng);
    g.x0 = g.x = r + u01(rng) * (L - d);
    g.y = r + u01(rng) * std::max(0.0, D - d);
    g.z = sc.gas_above_min_d * d + u01(rng) * (H - sc.gas_above_min_d * d - d);
    g.vx = sc.gas_speed_m_s * std::cos(a), g.vz = sc.gas_speed_m_s * std::sin(a);
    g.gas = true;
    g.xmin = r, g.xmax = L - r;
    gr.push_back(g);
  }
  out.species.resize(gr.size());
  for (auto& sp : out.species) sp = u01(rng) < s.steel_fraction ? 1 : 0;
  const auto lift = detail::inelastic_lift(s, s.frames);
  const double w = 2 * std::numbers::pi * s.shake_hz, A = s.amplitude_m(), dt = 1.0 / s.fps;
  const double k = 2 * std::numbers::pi / (sc.wave_length_d * d);
  // OU jitter: correlation time one period.
  const double decay = std::exp(-s.shake_hz * dt), kick = std::sqrt(1 - decay * decay) * sc.jitter_d * d;
  for (int f = 0; f < s.frames; ++f) {
    const double t = f * dt, zb = A * std::sin(w * t);
    out.time_s.push_back(t);
    out.box_z_m.push_back(zb);
    const double wave = std::cos(0.5 * w * t + 0.25 * std::numbers::pi);
    for (auto& g : gr) {
      double x, z;
      if (g.gas) {
        if (f > 0) {
          g.vz -= 9.81 * dt;
          g.x += g.vx * dt;
          g.z += g.vz * dt;
          if (g.x < g.xmin) g.x = 2 * g.xmin - g.x, g.vx = std::fabs(g.vx);
          if (g.x > g.xmax) g.x = 2 * g.xmax - g.x, g.vx = -std::fabs(g.vx);
          if (g.z > H - r) g.z = 2 * (H - r) - g.z, g.vz = -std::fabs(g.vz);
          if (g.z < r) g.z = 2 * r - g.z, g.vz = std::fabs(g.vz);
        }
        x = g.x, z = g.z;
      } else {
        if (f > 0) {
          g.jx = decay * g.jx + kick * n01(rng);
          g.jz = decay * g.jz + kick * n01(rng);
        }
        x = std::clamp(g.x0 + g.jx, r, L - r);
        z = std::max(r, g.z0 + g.jz);
        if (part_at(g.x0) == GranularPart::kBounce)
          z += lift[static_cast<std::size_t>(f)];
        else
          z += std::max(0.0, sc.wave_amplitude_d * d * std::cos(k * g.x0) * wave);
      }
      out.position_m.push_back(static_cast<float>(x));
      out.position_m.push_back(static_cast<float>(g.y));
      out.position_m.push_back(static_cast<float>(zb + z));
    }
  }
  return out;
}

inline void write_granular_file(const std::string& path, const GranularScene& sc) {
  SimSpec s = sc.box;
  const SimData data = make_granular_data(sc);
  s.particles = static_cast<int>(data.species.size());
  write_sim_file(path, s, data);
}

}  // namespace shakelab::test
