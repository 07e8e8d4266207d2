#pragma once
// Synthetic PIV image pairs under known displacement fields: the test harness and
// `shakelab piv-synth`.
//
// Truth convention (central difference, matching deformation PIV): a particle whose
// mid-point position is p appears at p - d(p)/2 in image A and at p + d(p)/2 in
// image B, so the exact field at any point x is d(x). Coordinates as in field.hpp
// (continuous px, x right, y down).
#include <cstdint>
#include <string>
#include <vector>

#include "shakelab/piv/field.hpp"
#include "shakelab/vision/image.hpp"

namespace shakelab::piv {

enum class FlowKind { kUniform, kShear, kRotation, kLambOseen, kRolls };
const char* to_string(FlowKind k);
FlowKind parse_flow_kind(const std::string& text, const std::string& option);

struct FlowOptions {
  FlowKind kind = FlowKind::kUniform;
  double u_px = 2.5, v_px = 1.25;  // uniform: displacement, px/frame
  double shear_per_frame = 0.05;   // shear: u = shear * (y - H/2), v = 0 (px/frame per px)
  // Solid-body rotation about the image centre, clockwise on screen:
  // u = -omega (y - yc), v = omega (x - xc), omega in rad/frame.
  double omega_rad = 0.02;
  // Lamb-Oseen vortex at the image centre, clockwise on screen: tangential
  // displacement u_t(r) = peak / 0.71533 * (rc / r) (1 - exp(-1.25643 r^2 / rc^2)),
  // whose maximum, `vortex_peak_px`, is reached at r = rc.
  double vortex_peak_px = 6.0;
  double vortex_core_px = 40.0;
  // Convection rolls: `rolls` counter-rotating cells across the width, from the
  // stream function psi = C sin(pi x / L) sin(pi y / H) (L = width / rolls,
  // H = height): u = dpsi/dy, v = -dpsi/dx, divergence-free; C is chosen so that
  // the largest of max|u|, max|v| equals roll_amplitude_px.
  int rolls = 4;
  double roll_amplitude_px = 3.0;
  // Throws Error naming the field.
  void validate() const;
};

// The exact displacement at (x, y) for an image of width x height.
void displacement(const FlowOptions& flow, int width, int height, double x, double y, double& u,
                  double& v);

struct ParticleOptions {
  int width_px = 256, height_px = 256;
  double diameter_px = 2.8;        // e^-2 particle-image diameter
  double density_per_px2 = 0.05;   // particles per pixel
  double intensity_spread = 0.3;   // peak intensities uniform in [1 - spread, 1] x peak
  double peak_level = 0.7;         // peak intensity, fraction of full scale
  double noise_sigma = 0.0;        // Gaussian noise s.d., fraction of full scale
  double loss_fraction = 0.0;      // fraction of particles present in only one image
  int bit_depth = 8;
  std::uint64_t seed = 1;
  // Granular mode: densely packed disks (glass and steel balls) instead of Gaussian
  // particle images; disk_diameter_px across.
  bool granular = false;
  double disk_diameter_px = 10.0;
  void validate() const;
};

struct SyntheticPair {
  vision::Image<std::uint16_t> a, b;  // frames, values 0 .. 2^bit_depth - 1
  int bit_depth = 8;
};

// Renders the pair. Deterministic for a given seed.
SyntheticPair render_pair(const FlowOptions& flow, const ParticleOptions& particles);

// A short movie: frame k shows each particle at p + (k - (count - 1) / 2) d(p), i.e.
// straight pathlines. Consecutive frames then differ by d at each particle's mean
// position: exact for a uniform flow, approximate (drift of order |d| grad d) for
// the others. For count = 2 this is render_pair.
std::vector<vision::Image<std::uint16_t>> render_frames(const FlowOptions& flow, const ParticleOptions& particles,
                                                         int count);

// The exact field sampled on a grid (spacing step px, first centre at step/2).
VectorField truth_field(const FlowOptions& flow, int width, int height, int step_px);

}  // namespace shakelab::piv
