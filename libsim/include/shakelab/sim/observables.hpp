#pragma once
// Observables of a binary mixture at one instant: segregation indices, energy
// partition, centre-of-mass heights, granular temperature; and coarse-grained
// fields on an x-z grid. Pure functions of positions, velocities and species.
#include <cstdint>
#include <vector>

#include "shakelab/sim/simulation.hpp"

namespace shakelab::sim {

// Segregation index along one axis (Rivas et al. 2011; the study's eq. 3):
//   delta = 1 - sum_b n_g(b) n_s(b) / sqrt(sum_b n_g(b)^2 sum_b n_s(b)^2)
// with bins of width bin_m from lo_m (coordinate values outside [lo, lo + n bin)
// go to the end bins). 0 = perfectly mixed (same profile), 1 = fully separated (no
// bin holds both). NaN when a species is absent.
double segregation_index(const std::vector<double>& coord, const std::vector<int>& species,
                         double lo_m, double bin_m, int bins);

struct Observation {
  double time_s = 0, box_z_m = 0;
  double delta_x = 0, delta_z = 0;  // NaN when a species is absent
  double energy_ratio = 0;          // E_s / E_g = <m_s C_s^2> / <m_g C_g^2>; NaN if a species absent
  double mean_mc2_J[2] = {0, 0};    // <m C^2> per species (glass, steel); NaN if absent
  double ke_trans_J[2] = {0, 0};    // per species (glass, steel), sum over particles
  double ke_rot_J[2] = {0, 0};
  double com_z_m[2] = {0, 0};       // mean height per species, lab frame
  double granular_temperature_m2_s2 = 0;  // <|C|^2> / 3 over all particles
};

// C is the velocity relative to the centre-of-mass velocity of all particles (the
// bed's collective vertical motion is removed). z bins are measured from the base
// at that instant (z - z_box(t)), one diameter wide; x bins one diameter wide.
Observation observe(const Simulation& sim, double t);

// Coarse-grained fields: time averages on an x-z grid (box frame: z from the base),
// averaged over y. Solid fraction = particle volume per cell volume (each particle
// counted in the cell of its centre); velocities are particle averages.
class FieldAverager {
 public:
  FieldAverager(double length_m, double height_m, double depth_m, double cell_m, double particle_volume_m3);
  void add(const Simulation& sim, double t);
  int nx() const { return nx_; }
  int nz() const { return nz_; }
  double cell_m() const { return cell_; }
  std::int64_t samples() const { return samples_; }
  // [nz, nx], row 0 at the base.
  std::vector<double> solid_fraction() const;
  std::vector<double> mean_velocity(int axis) const;  // NaN where empty
  // Raw accumulators (checkpoints).
  std::vector<double> count_, vsum_x_, vsum_z_;
  std::int64_t samples_ = 0;

 private:
  double L_, H_, D_, cell_, vp_;
  int nx_, nz_;
};

}  // namespace shakelab::sim
