#pragma once
// Synthetic granular movies with known motion, for tests, benchmarks and the
// bundled sample movie: disks drawn with anti-aliased edges, and a kinematic
// (not physical: see libsim for physics) model of a vibrated cell in which a dense
// bed with a period-2 standing wave sits beside a dilute, asynchronous gas.
#include <cstdint>
#include <random>
#include <vector>

#include "shakelab/vision/image.hpp"

namespace shakelab::vision {

// A disk in image coordinates (x right, y down), drawn with grey level `level`.
struct Disk {
  double x_px = 0, y_px = 0, radius_px = 1;
  std::uint8_t level = 255;
};

// Draw disks in order (later ones on top). Edges are anti-aliased over edge_px
// (0: exact binary disks, a pixel is inside when its centre is).
void draw_disks(Image<std::uint8_t>& image, const std::vector<Disk>& disks, double edge_px = 1.0);

struct SyntheticBedOptions {
  int width_px = 512;
  int height_px = 256;
  double diameter_px = 5.0;
  double fps = 1000.0;            // camera rate
  double shake_hz = 27.3;         // drive frequency f
  double amplitude_px = 15.0;     // base amplitude A (3 d at 5 px/d)
  double base_rest_row = 230.0;   // base position at phase 0 (image row)
  double wave_fraction = 0.5;     // right-hand part of the cell with the period-2 wave
  double bed_layers = 3.0;        // bed depth in diameters
  double wave_amplitude_d = 1.5;  // standing-wave amplitude in diameters
  double wave_length_d = 20.0;    // standing-wave wavelength in diameters
  int gas_particles = 120;        // particles in the gas part (left)
  double gas_speed_px_per_frame = 1.5;
  std::uint8_t background = 20, particle = 230, wall = 120;
  double noise_sigma = 4.0;       // Gaussian sensor noise, grey levels
  std::uint64_t seed = 1;
};

// The model: base at row base_rest_row - A sin(2 pi f t). In the wave part, bed
// columns sit on the base with surface height
//   h(x, t) = bed_layers d + a cos(k x) cos(pi f t)   (period 2/f: subharmonic);
// in the gas part, particles fly ballistically with random velocities, bouncing off
// the walls, the lid and the moving base (asynchronous).
class SyntheticBed {
 public:
  explicit SyntheticBed(const SyntheticBedOptions& options);
  const SyntheticBedOptions& options() const { return opt_; }
  // Frames must be requested in increasing order (the gas is integrated forward).
  void render(std::int64_t frame, Image<std::uint8_t>& out);
  // Row of the base's top surface at time t.
  double base_row(double t_s) const;
  // Column where the wave part begins.
  double boundary_px() const { return opt_.width_px * (1.0 - opt_.wave_fraction); }

 private:
  struct Gas {
    double x, y, vx, vy;
  };
  void advance_gas_to(std::int64_t frame);
  SyntheticBedOptions opt_;
  std::vector<Gas> gas_;
  std::int64_t gas_frame_ = 0;
  std::mt19937_64 rng_;
  std::vector<Disk> disks_;
};

}  // namespace shakelab::vision
