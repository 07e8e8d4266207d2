#include "shakelab/sim/sim_file.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>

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

double SimHeader::layers(std::int64_t n) const {
  const double cell = packing_fraction * box_length_m * box_depth_m;
  return cell > 0 ? static_cast<double>(n) * std::numbers::pi * particle_diameter_m * particle_diameter_m / (6.0 * cell) : 0.0;
}

namespace {
// The value of `key = number` in a TOML text (first occurrence, any table); NaN if
// absent. Enough for one numeric key of the canonical scene the simulator stores.
double toml_number(const std::string& toml, const std::string& key) {
  std::size_t pos = 0;
  while ((pos = toml.find(key, pos)) != std::string::npos) {
    const bool starts_line = pos == 0 || toml[pos - 1] == '\n' || toml[pos - 1] == ' ' || toml[pos - 1] == '.';
    std::size_t i = pos + key.size();
    while (i < toml.size() && toml[i] == ' ') ++i;
    if (starts_line && i < toml.size() && toml[i] == '=') {
      try {
        return std::stod(toml.substr(i + 1));
      } catch (const std::exception&) {
        return std::nan("");
      }
    }
    pos += key.size();
  }
  return std::nan("");
}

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
  if (const double phi = toml_number(h.scene_toml, "packing_fraction"); phi > 0 && phi < 1) h.packing_fraction = phi;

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
  read_frame(positions_, "position_m", frame, xyz);
}

bool SimFile::read_snapshot(const std::string& name, std::int64_t frame, std::vector<float>& out) const {
  const std::string full = "/sim/snapshots/" + name;
  if (!reader_->exists(full)) return false;
  const auto d = reader_->dims(full);
  if (d.size() != 3 || static_cast<std::int64_t>(d[0]) != frame_count_ || d[1] != species_.size() || d[2] != 3)
    throw Error("simulation file '" + path_ + "': " + full + " should be [frames, N, 3]");
  SHAKELAB_ASSERT(frame >= 0 && frame < frame_count_);
  try {
    read_frame(reader_->file().openDataSet(full), name, frame, out);
  } catch (const H5::Exception& e) {
    throw Error("cannot open " + full + " in '" + path_ + "': " + e.getDetailMsg());
  }
  return true;
}

void SimFile::read_frame(const H5::DataSet& ds, const std::string& name, std::int64_t frame,
                         std::vector<float>& out) const {
  const hsize_t n = species_.size();
  out.resize(static_cast<std::size_t>(n) * 3);
  if (n == 0) return;
  const hsize_t offset[3] = {static_cast<hsize_t>(frame), 0, 0};
  const hsize_t count[3] = {1, n, 3};
  try {
    H5::DataSpace fspace = ds.getSpace();
    fspace.selectHyperslab(H5S_SELECT_SET, count, offset);
    H5::DataSpace mspace(3, count);
    ds.read(out.data(), H5::PredType::NATIVE_FLOAT, mspace, fspace);
  } catch (const H5::Exception& e) {
    throw Error("cannot read " + name + " of snapshot " + std::to_string(frame) + " in '" + path_ + "': " +
                e.getDetailMsg());
  }
}

void write_thin_copy(const SimFile& in, const std::string& out_path, std::int64_t first, std::int64_t last,
                     bool velocities, const vision::Provenance& provenance) {
  if (!in.has_snapshots()) throw Error("simulation file '" + in.path() + "' has no snapshots to copy");
  last = std::min(last < 0 ? in.frame_count() : last, in.frame_count());
  if (first < 0 || first >= last)
    throw Error("thin copy of '" + in.path() + "': frames " + std::to_string(first) + ":" + std::to_string(last) +
                " select nothing (" + std::to_string(in.frame_count()) + " snapshots)");
  const SimHeader& h = in.header();
  vision::H5Writer w(out_path);
  w.write_provenance(provenance);
  try {
    w.file().createGroup("/sim");
    w.file().createGroup("/sim/snapshots");
  } catch (const H5::Exception& e) {
    throw Error("cannot write '" + out_path + "': " + e.getDetailMsg());
  }
  w.write("/sim/species", in.species(), {{"units", std::string("0 = glass, 1 = steel")}});
  w.set_attrs("/sim", {{"particle_diameter_m", h.particle_diameter_m},
                       {"box_length_m", h.box_length_m},
                       {"box_depth_m", h.box_depth_m},
                       {"box_height_m", h.box_height_m},
                       {"shake_hz", h.shake_hz},
                       {"amplitude_m", h.amplitude_m},
                       {"gamma", h.gamma},
                       {"gravity_m_s2", h.gravity_m_s2},
                       {"periodic_y", std::int64_t{h.periodic_y ? 1 : 0}},
                       {"seed", h.seed},
                       {"n_particles", h.n_particles},
                       {"n_glass", h.n_glass},
                       {"n_steel", h.n_steel},
                       {"scene_toml", h.scene_toml},
                       {"thin_copy_of", in.path()}});
  const auto b = static_cast<std::size_t>(first), e = static_cast<std::size_t>(last);
  w.write("/sim/snapshots/time_s", std::vector<double>(in.time_s().begin() + b, in.time_s().begin() + e),
          {{"units", std::string("s")}});
  w.write("/sim/snapshots/box_z_m", std::vector<double>(in.box_z_m().begin() + b, in.box_z_m().begin() + e),
          {{"units", std::string("m")}});
  const std::vector<hsize_t> rec{static_cast<hsize_t>(in.particle_count()), 3};
  std::vector<std::pair<std::string, std::string>> sets{{"position_m", "m"}};
  if (velocities) sets.emplace_back("velocity_m_s", "m/s");
  std::vector<float> buf;
  for (const auto& [name, units] : sets) {
    if (!in.read_snapshot(name, first, buf)) continue;  // e.g. no velocities stored
    vision::H5Appender<float> app(w, "/sim/snapshots/" + name, rec, {{"units", units}}, 4);
    for (std::int64_t f = first; f < last; ++f) {
      in.read_snapshot(name, f, buf);
      app.append(buf.data());
    }
  }
  std::int64_t offset = 0;
  {
    vision::H5Reader r(in.path());
    if (r.has_attr("/sim/snapshots", "first_frame_index")) offset = r.attr_int("/sim/snapshots", "first_frame_index");
  }
  w.set_attrs("/sim/snapshots", {{"fps", in.fps()}, {"first_frame_index", offset + first}});
  w.close();
}

}  // namespace shakelab::sim
