#pragma once
// Reading the simulation file that `shakelab simulate` writes (layout: docs/formats.md,
// "Simulation"; the renderer needs only the /sim attributes, /sim/species and
// /sim/snapshots/{time_s, box_z_m, position_m}).
//
// Lab frame (SI units): x along the cell length (0 at the left side wall, right as
// the camera sees it), y across the cell depth (0 at the front wall, nearest the
// camera; the camera looks along +y), z vertical and upward, z = 0 the base's rest
// height. The box moves as a whole: its base is at z = box_z_m(t).
//
// Thread-safety: a SimFile is not safe for concurrent use (one HDF5 handle).
#include <H5Cpp.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "shakelab/vision/hdf5_io.hpp"

namespace shakelab::sim {

// The /sim group's attributes.
struct SimHeader {
  double particle_diameter_m = 0;
  double box_length_m = 0;  // L (x)
  double box_depth_m = 0;   // D (y)
  double box_height_m = 0;  // H (z)
  double shake_hz = 0;      // f
  double amplitude_m = 0;   // A
  double gamma = 0;         // nominal 4 pi^2 A f^2 / g
  double gravity_m_s2 = 9.81;
  bool periodic_y = false;
  std::int64_t seed = 0;
  std::int64_t n_particles = 0, n_glass = 0, n_steel = 0;
  std::string scene_toml;
  // fill.packing_fraction of the scene (from scene_toml; 0.6, the simulator's
  // default, when absent).
  double packing_fraction = 0.6;
  // Filling height in layers, the F of the experiments (F_g for glass, F_s for
  // steel), as the simulator's scenes define it: n spheres of volume pi d^3 / 6 fill
  // a height F d of the L x D cell at packing fraction phi, F = n pi d^2 / (6 phi L D).
  double layers(std::int64_t n) const;
};

// Species codes in /sim/species.
inline constexpr std::uint8_t kGlass = 0;
inline constexpr std::uint8_t kSteel = 1;

// True if `path` is an HDF5 file with the dataset /sim/species (the contract's
// test). Never throws: unreadable or non-HDF5 files give false.
bool is_simulation_file(const std::string& path);

class SimFile {
 public:
  // Opens and checks the file: every attribute and dataset the renderer needs must be
  // present with the right shape. Throws shakelab::Error naming the file and the
  // missing or malformed item.
  explicit SimFile(const std::string& path);
  const std::string& path() const { return path_; }
  const SimHeader& header() const { return header_; }
  const std::vector<std::uint8_t>& species() const { return species_; }
  std::int64_t particle_count() const { return static_cast<std::int64_t>(species_.size()); }

  // Snapshots (present when the run was made with --frames-fps).
  bool has_snapshots() const { return frame_count_ > 0; }
  std::int64_t frame_count() const { return frame_count_; }
  double fps() const { return fps_; }
  const std::vector<double>& time_s() const { return time_s_; }
  const std::vector<double>& box_z_m() const { return box_z_m_; }
  // Positions of all particles at snapshot `frame` (0-based), as N x 3 floats
  // (x, y, z in metres, lab frame). Throws shakelab::Error on a read failure.
  void read_positions(std::int64_t frame, std::vector<float>& xyz) const;
  // Any [frames, N, 3] float dataset of /sim/snapshots (e.g. "velocity_m_s") at one
  // frame; false if the file does not have it.
  bool read_snapshot(const std::string& name, std::int64_t frame, std::vector<float>& out) const;

 private:
  std::string path_;
  SimHeader header_;
  std::vector<std::uint8_t> species_;
  std::int64_t frame_count_ = 0;
  double fps_ = 0;
  std::vector<double> time_s_, box_z_m_;
  void read_frame(const H5::DataSet& ds, const std::string& name, std::int64_t frame, std::vector<float>& out) const;
  std::unique_ptr<vision::H5Reader> reader_;
  mutable H5::DataSet positions_;
};

// A thin copy: the /sim attributes, /sim/species and the snapshots of frames
// [first, last) (time_s, box_z_m, position_m, and velocity_m_s when `velocities`),
// in the same layout, so it is itself a simulation file (for sample data). The
// snapshots group gets `first_frame_index` = first + the source's own value.
// Throws shakelab::Error naming the file; the caller handles the .partial name.
void write_thin_copy(const SimFile& in, const std::string& out_path, std::int64_t first, std::int64_t last,
                     bool velocities, const vision::Provenance& provenance);

}  // namespace shakelab::sim
