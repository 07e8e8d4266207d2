#include "shakelab/sim/sim_file.hpp"

#include <cmath>
#include <filesystem>

#include "shakelab/vision/error.hpp"
#include "shakelab/vision/frame_source.hpp"

namespace shakelab::sim {

bool is_simulation_file(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return false;
  if (!vision::is_hdf5_file(path)) return false;
  H5::Exception::dontPrint();
  try {
    H5::H5File f(path, H5F_ACC_RDONLY);
    if (!f.nameExists("/sim")) return false;
    if (f.childObjType("/sim") != H5O_TYPE_GROUP) return false;
    return f.nameExists("/sim/species");
  } catch (const H5::Exception&) {
    return false;
  }
}

namespace {
double positive_attr(const vision::H5Reader& r, const char* name) {
  const double v = r.attr_double("/sim", name);
  if (!(v > 0) || !std::isfinite(v))
    throw Error("simulation file '" + r.path() + "': /sim attribute " + name + " = " +
                std::to_string(v) + ", expected a finite value > 0");
  return v;
}
}  // namespace

SimFile::SimFile(const std::string& path) : path_(path) {
  if (!is_simulation_file(path))
    throw Error("'" + path + "' is not a simulation file (expected HDF5 with the dataset /sim/species)");
  reader_ = std::make_unique<vision::H5Reader>(path);
  const auto& r = *reader_;
  SimHeader& h = header_;
  h.particle_diameter_m = positive_attr(r, "particle_diameter_m");
  h.box_length_m = positive_attr(r, "box_length_m");
  h.box_depth_m = positive_attr(r, "box_depth_m");
  h.box_height_m = positive_attr(r, "box_height_m");
  h.shake_hz = r.attr_double("/sim", "shake_hz");
  h.amplitude_m = r.attr_double("/sim", "amplitude_m");
  if (!(h.amplitude_m >= 0) || !(h.shake_hz >= 0))
    throw Error("simulation file '" + path + "': negative /sim shake_hz or amplitude_m");
  h.gamma = r.has_attr("/sim", "gamma") ? r.attr_double("/sim", "gamma") : 0.0;
  h.gravity_m_s2 = r.has_attr("/sim", "gravity_m_s2") ? r.attr_double("/sim", "gravity_m_s2") : 9.81;
  h.periodic_y = r.has_attr("/sim", "periodic_y") && r.attr_int("/sim", "periodic_y") != 0;
  h.seed = r.has_attr("/sim", "seed") ? r.attr_int("/sim", "seed") : 0;
  species_ = r.read<std::uint8_t>("/sim/species");
  h.n_particles = r.has_attr("/sim", "n_particles") ? r.attr_int("/sim", "n_particles")
                                                     : static_cast<std::int64_t>(species_.size());
  if (h.n_particles != static_cast<std::int64_t>(species_.size()))
    throw Error("simulation file '" + path + "': /sim n_particles = " + std::to_string(h.n_particles) +
                " but /sim/species has " + std::to_string(species_.size()) + " entries");
  h.n_glass = h.n_steel = 0;
  for (auto s : species_) {
    if (s == kGlass)
      ++h.n_glass;
    else if (s == kSteel)
      ++h.n_steel;
    else
      throw Error("simulation file '" + path + "': /sim/species holds code " + std::to_string(s) +
                  ", expected 0 (glass) or 1 (steel)");
  }
  h.scene_toml = r.has_attr("/sim", "scene_toml") ? r.attr_string("/sim", "scene_toml") : std::string();

  if (!r.exists("/sim/snapshots/position_m")) return;  // a run without --frames-fps
  for (const char* name : {"/sim/snapshots/time_s", "/sim/snapshots/box_z_m"})
    if (!r.exists(name))
      throw Error("simulation file '" + path + "' has /sim/snapshots/position_m but no " + name);
  if (!r.has_attr("/sim/snapshots", "fps"))
    throw Error("simulation file '" + path + "': /sim/snapshots has no attribute fps (frames/s)");
  fps_ = r.attr_double("/sim/snapshots", "fps");
  if (!(fps_ > 0))
    throw Error("simulation file '" + path + "': /sim/snapshots fps = " + std::to_string(fps_) + ", expected > 0");
  const auto pd = r.dims("/sim/snapshots/position_m");
  if (pd.size() != 3 || pd[1] != species_.size() || pd[2] != 3)
    throw Error("simulation file '" + path + "': /sim/snapshots/position_m should be [frames, " +
                std::to_string(species_.size()) + ", 3]");
  frame_count_ = static_cast<std::int64_t>(pd[0]);
  time_s_ = r.read<double>("/sim/snapshots/time_s");
  box_z_m_ = r.read<double>("/sim/snapshots/box_z_m");
  if (static_cast<std::int64_t>(time_s_.size()) != frame_count_ ||
      static_cast<std::int64_t>(box_z_m_.size()) != frame_count_)
    throw Error("simulation file '" + path + "': /sim/snapshots time_s, box_z_m and position_m disagree on the "
                "number of frames (" + std::to_string(time_s_.size()) + ", " + std::to_string(box_z_m_.size()) +
                ", " + std::to_string(frame_count_) + ")");
  try {
    positions_ = reader_->file().openDataSet("/sim/snapshots/position_m");
  } catch (const H5::Exception& e) {
    throw Error("cannot open /sim/snapshots/position_m in '" + path + "': " + e.getDetailMsg());
  }
}

void SimFile::read_positions(std::int64_t frame, std::vector<float>& xyz) const {
  SHAKELAB_ASSERT(frame >= 0 && frame < frame_count_);
  const hsize_t n = species_.size();
  xyz.resize(static_cast<std::size_t>(n) * 3);
  if (n == 0) return;
  const hsize_t offset[3] = {static_cast<hsize_t>(frame), 0, 0};
  const hsize_t count[3] = {1, n, 3};
  try {
    H5::DataSpace fspace = positions_.getSpace();
    fspace.selectHyperslab(H5S_SELECT_SET, count, offset);
    H5::DataSpace mspace(3, count);
    positions_.read(xyz.data(), H5::PredType::NATIVE_FLOAT, mspace, fspace);
  } catch (const H5::Exception& e) {
    throw Error("cannot read snapshot " + std::to_string(frame) + " of '" + path_ + "': " + e.getDetailMsg());
  }
}

}  // namespace shakelab::sim
