#include "shakelab/sim/sim_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <numbers>

#include "shakelab/vision/error.hpp"
#include "shakelab/vision/frame_source.hpp"

#include <cerrno>

#include "shakelab/core/fs_error.hpp"
#include "shakelab/core/hdf5_api.hpp"
#include "shakelab/core/hdf5_chunks.hpp"
#include "shakelab/core/hdf5_io.hpp"
#include "shakelab/core/hdf5_probe.hpp"

namespace shakelab::sim {

bool is_simulation_file(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return false;
  if (!vision::is_hdf5_file(path)) return false;
  core::hdf5_quiet();
  core::H5Id f;
  try {
    f = core::hdf5_open_read(path);  // damaged headers refused first (hdf5_probe.hpp)
  } catch (const core::Hdf5Exception& e) {
    // HDF5's file lock: another program (a running simulate) writes it.
    const std::string why = core::hdf5_failure(e, path);
    if (why.find(core::errno_text(EWOULDBLOCK)) != std::string::npos)
      throw Error("'" + path + "' is open for writing by another program (HDF5 file lock: " + why +
                  "); wait for it to finish");
    return false;
  }
  if (!core::hdf5_path_exists(f.get(), "/sim")) return false;
  H5O_info_t info{};
  if (core::hdf5_api().H5Oget_info_by_name2(f.get(), "/sim", &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0 ||
      info.type != H5O_TYPE_GROUP)
    return false;
  return core::hdf5_path_exists(f.get(), "/sim/species");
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

// A value for a message: %g (never 309 digits), nan and inf by name.
std::string value_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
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
  reader_ = std::make_unique<vision::H5Reader>(path, /*probe=*/false);  // is_simulation_file probed it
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
  if (!(fps_ > 0) || !std::isfinite(fps_))
    throw Error("simulation file '" + path + "': /sim/snapshots fps = " + std::to_string(fps_) + ", expected a finite value > 0");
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
  // Finite times in order and finite base heights (issue 15): a damaged file is
  // refused here, naming the dataset, the frame and the value, rather than giving
  // NaN pictures or a phase pairing that never matches.
  for (std::size_t k = 0; k < time_s_.size(); ++k) {
    if (!std::isfinite(time_s_[k]) || (k > 0 && time_s_[k] < time_s_[k - 1]))
      throw Error("simulation file '" + path + "': /sim/snapshots/time_s[" + std::to_string(k) + "] = " +
                  value_text(time_s_[k]) + ", expected finite times in increasing order");
    if (!std::isfinite(box_z_m_[k]))
      throw Error("simulation file '" + path + "': /sim/snapshots/box_z_m[" + std::to_string(k) + "] = " +
                  value_text(box_z_m_[k]) + ", expected a finite height");
  }
  positions_ = core::H5Id(core::hdf5_api().H5Dopen2(reader_->file(), "/sim/snapshots/position_m", H5P_DEFAULT));
  if (!positions_.valid())
    throw Error("cannot open /sim/snapshots/position_m in '" + path + "': H5Dopen2 failed");
}

void SimFile::read_positions(std::int64_t frame, std::vector<float>& xyz) const {
  SHAKELAB_ASSERT(frame >= 0 && frame < frame_count_);
  read_frame(positions_.get(), "position_m", frame, xyz);
}

SimFile::Fields SimFile::read_fields() const {
  Fields f;
  const vision::H5Reader& r = *reader_;
  if (!r.exists("/sim/fields/vx_m_s")) return f;
  for (const char* n : {"/sim/fields/vz_m_s", "/sim/fields/solid_fraction"})
    if (!r.exists(n)) throw Error("'" + path_ + "': /sim/fields/vx_m_s without " + std::string(n));
  std::vector<hsize_t> dims;
  f.vx_m_s = r.read<double>("/sim/fields/vx_m_s", &dims);
  f.vz_m_s = r.read<double>("/sim/fields/vz_m_s");
  f.solid_fraction = r.read<double>("/sim/fields/solid_fraction");
  f.cell_m = r.attr_double("/sim/fields", "cell_m");
  if (dims.size() != 2 || f.vz_m_s.size() != f.vx_m_s.size() || f.solid_fraction.size() != f.vx_m_s.size() ||
      !(f.cell_m > 0))
    throw Error("'" + path_ + "': /sim/fields datasets must be [nz, nx] of one shape with cell_m > 0");
  f.nz = static_cast<int>(dims[0]);
  f.nx = static_cast<int>(dims[1]);
  return f;
}

bool SimFile::read_snapshot(const std::string& name, std::int64_t frame, std::vector<float>& out) const {
  const std::string full = "/sim/snapshots/" + name;
  if (!reader_->exists(full)) return false;
  const auto d = reader_->dims(full);
  if (d.size() != 3 || static_cast<std::int64_t>(d[0]) != frame_count_ || d[1] != species_.size() || d[2] != 3)
    throw Error("simulation file '" + path_ + "': " + full + " should be [frames, N, 3]");
  SHAKELAB_ASSERT(frame >= 0 && frame < frame_count_);
  const core::H5Id ds(core::hdf5_api().H5Dopen2(reader_->file(), full.c_str(), H5P_DEFAULT));
  if (!ds.valid()) throw Error("cannot open " + full + " in '" + path_ + "': H5Dopen2 failed");
  read_frame(ds.get(), name, frame, out);
  return true;
}

void SimFile::read_frame(hid_t ds, const std::string& name, std::int64_t frame, std::vector<float>& out) const {
  const hsize_t n = species_.size();
  out.resize(static_cast<std::size_t>(n) * 3);
  if (n == 0) return;
  const hsize_t offset[3] = {static_cast<hsize_t>(frame), 0, 0};
  const hsize_t count[3] = {1, n, 3};
  const core::Hdf5Api& h = core::hdf5_api();
  using core::h5_check;
  try {
    const core::H5Id fspace(h5_check(h.H5Dget_space(ds), "H5Dget_space"));
    h5_check(h.H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, offset, nullptr, count, nullptr), "H5Sselect_hyperslab");
    const core::H5Id mspace(h5_check(h.H5Screate_simple(3, count, nullptr), "H5Screate_simple"));
    // Damaged deflate chunks are refused before libhdf5 decodes them (hdf5_chunks.hpp).
    core::ChunkCheck(ds, "dataset /sim/snapshots/" + name + " of '" + path_ + "'").check(offset, count);
    h5_check(h.H5Dread(ds, h.H5T_NATIVE_FLOAT_g, mspace.get(), fspace.get(), H5P_DEFAULT, out.data()), "H5Dread");
  } catch (const core::Hdf5Exception& e) {
    throw Error("cannot read " + name + " of snapshot " + std::to_string(frame) + " in '" + path_ + "': " +
                e.what());
  }
  // Every value finite; positions within a box size of the box (they lie inside it:
  // the margin only spares files from runs with a periodic y axis or a moving base
  // far from z = 0 being refused for no reason).
  const double reach_m = 2 * (header_.box_length_m + header_.box_depth_m + header_.box_height_m) +
                         (frame < static_cast<std::int64_t>(box_z_m_.size())
                              ? std::fabs(box_z_m_[static_cast<std::size_t>(frame)])
                              : 0.0);
  const bool is_position = name == "position_m";
  for (std::size_t k = 0; k < out.size(); ++k) {
    const double v = out[k];
    if (std::isfinite(v) && (!is_position || std::fabs(v) <= reach_m)) continue;
    throw Error("simulation file '" + path_ + "': /sim/snapshots/" + name + " of snapshot " + std::to_string(frame) +
                ", particle " + std::to_string(k / 3) + ", " + "xyz"[k % 3] + " = " + value_text(v) +
                (is_position ? ", expected a finite position inside the box" : ", expected a finite value"));
  }
}

void write_thin_copy(const SimFile& in, const std::string& out_path, std::int64_t first, std::int64_t last,
                     bool velocities, const vision::Provenance& provenance) {
  if (!in.has_snapshots()) throw Error("simulation file '" + in.path() + "' has no snapshots to copy");
  last = std::min(last < 0 ? in.frame_count() : last, in.frame_count());
  if (first < 0 || first >= last)
    throw Error("thin copy of '" + in.path() + "': frames " + std::to_string(first) + ":" + std::to_string(last) +
                " select nothing (" + std::to_string(in.frame_count()) + " snapshots)");
  std::int64_t offset = 0;
  {
    vision::H5Reader r(in.path());
    if (r.has_attr("/sim/snapshots", "first_frame_index")) offset = r.attr_int("/sim/snapshots", "first_frame_index");
  }
  std::vector<float> pos, vel;
  // Velocities only when asked for and stored.
  const bool with_v = velocities && in.read_snapshot("velocity_m_s", first, vel);
  SimFileWriter w(out_path, provenance);
  w.write_header(in.header(), in.species(), {{"thin_copy_of", in.path()}});
  w.begin_snapshots(in.particle_count(), in.fps(), offset + first, {with_v, false});
  for (std::int64_t f = first; f < last; ++f) {
    in.read_positions(f, pos);
    if (with_v) in.read_snapshot("velocity_m_s", f, vel);
    const auto k = static_cast<std::size_t>(f);
    w.append_snapshot(in.time_s()[k], in.box_z_m()[k], pos.data(), with_v ? vel.data() : nullptr, nullptr);
  }
  w.close();
}

// ---------------------------------------------------------------- writer

const std::string& series_column_units(const std::string& column) {
  static const std::map<std::string, std::string> u = {
      {"time_s", "s"}, {"period", "drive periods completed"}, {"shake_hz", "Hz"},
      {"gamma", "1 (nominal 4 pi^2 A f^2 / g)"}, {"box_z_m", "m"}, {"delta_x", "1"}, {"delta_z", "1"},
      {"energy_ratio", "1 (E_s / E_g)"}, {"ke_trans_glass_J", "J"}, {"ke_trans_steel_J", "J"},
      {"ke_rot_glass_J", "J"}, {"ke_rot_steel_J", "J"}, {"com_z_glass_m", "m"}, {"com_z_steel_m", "m"},
      {"granular_temperature_m2_s2", "m^2/s^2"}, {"events", "events since the previous row"},
      {"collisions", "collisions since the previous row"}, {"tc_fraction", "1 (TC collisions / collisions)"},
      {"box_work_J", "J (work of the moving box on the particles since the previous row)"},
      {"loss_J", "J (kinetic energy lost in collisions since the previous row)"},
      {"energy_ratio_cycle", "1 (E_s / E_g of the period's cycle means; NaN in sampled rows)"}};
  const auto it = u.find(column);
  SHAKELAB_ASSERT(it != u.end());
  return it->second;
}

namespace {
void create_group(vision::H5Writer& w, const std::string& g) { w.create_group(g); }
}  // namespace

SimFileWriter::SimFileWriter(const std::string& path, const vision::Provenance& provenance) : h5_(path) {
  h5_.write_provenance(provenance);
  create_group(h5_, "/sim");
}

void SimFileWriter::write_header(const SimHeader& h, const std::vector<std::uint8_t>& species,
                                 const vision::Attrs& extra) {
  h5_.write("/sim/species", species, {{"units", std::string("0 = glass, 1 = steel")}});
  std::int64_t n_steel = 0;
  for (auto s : species) n_steel += s == kSteel ? 1 : 0;
  const auto n = static_cast<std::int64_t>(species.size());
  vision::Attrs a{{"particle_diameter_m", h.particle_diameter_m},
                  {"box_length_m", h.box_length_m},
                  {"box_depth_m", h.box_depth_m},
                  {"box_height_m", h.box_height_m},
                  {"shake_hz", h.shake_hz},
                  {"amplitude_m", h.amplitude_m},
                  {"gamma", h.gamma},
                  {"gravity_m_s2", h.gravity_m_s2},
                  {"periodic_y", std::int64_t{h.periodic_y ? 1 : 0}},
                  {"seed", h.seed},
                  {"n_particles", n},
                  {"n_glass", n - n_steel},
                  {"n_steel", n_steel},
                  {"scene_toml", h.scene_toml}};
  a.insert(a.end(), extra.begin(), extra.end());
  h5_.set_attrs("/sim", a);
}

void SimFileWriter::begin_snapshots(std::int64_t n, double fps, std::int64_t first_frame_index, SnapshotSet sets) {
  SHAKELAB_ASSERT(!snap_t_);
  create_group(h5_, "/sim/snapshots");
  const std::vector<hsize_t> rec{static_cast<hsize_t>(n), 3};
  const vision::Attrs ax{{"axes", std::string("frame, particle, (x, y, z) lab frame")}};
  auto attrs = [&](const char* units) {
    vision::Attrs a = ax;
    a.push_back({"units", std::string(units)});
    return a;
  };
  // Particle records 4 per chunk (a few MiB for thousands of particles), and the
  // scalars 4 per chunk too: H5Appender writes whole chunks only, so equal chunks keep
  // a killed run's partial file with as many times as positions.
  snap_t_ = std::make_unique<vision::H5Appender<double>>(h5_, "/sim/snapshots/time_s", std::vector<hsize_t>{},
                                                         vision::Attrs{{"units", std::string("s")}}, 4);
  snap_z_ = std::make_unique<vision::H5Appender<double>>(
      h5_, "/sim/snapshots/box_z_m", std::vector<hsize_t>{},
      vision::Attrs{{"units", std::string("m")}, {"definition", std::string("base height z_box(t), bi-parabolic")}},
      4);
  snap_r_ = std::make_unique<vision::H5Appender<float>>(h5_, "/sim/snapshots/position_m", rec, attrs("m"), 4);
  if (sets.velocity)
    snap_v_ = std::make_unique<vision::H5Appender<float>>(h5_, "/sim/snapshots/velocity_m_s", rec, attrs("m/s"), 4);
  if (sets.angular_velocity)
    snap_w_ = std::make_unique<vision::H5Appender<float>>(h5_, "/sim/snapshots/angular_velocity_rad_s", rec,
                                                          attrs("rad/s"), 4);
  h5_.set_attrs("/sim/snapshots", {{"fps", fps}, {"first_frame_index", first_frame_index}});
}

void SimFileWriter::append_snapshot(double time_s, double box_z_m, const float* position_m,
                                    const float* velocity_m_s, const float* angular_velocity_rad_s) {
  SHAKELAB_ASSERT(snap_t_);
  SHAKELAB_ASSERT((velocity_m_s != nullptr) == static_cast<bool>(snap_v_));
  SHAKELAB_ASSERT((angular_velocity_rad_s != nullptr) == static_cast<bool>(snap_w_));
  snap_t_->append(&time_s);
  snap_z_->append(&box_z_m);
  snap_r_->append(position_m);
  if (snap_v_) snap_v_->append(velocity_m_s);
  if (snap_w_) snap_w_->append(angular_velocity_rad_s);
  h5_.flush_if_due();  // after the whole snapshot: a flush never splits one
}

std::int64_t SimFileWriter::snapshots() const { return snap_t_ ? static_cast<std::int64_t>(snap_t_->size()) : 0; }

void SimFileWriter::write_series(const std::string& which, const std::vector<SeriesRow>& rows,
                                 const vision::Attrs& attrs) {
  SHAKELAB_ASSERT(which == "period" || which == "sampled");
  const std::string group = "/sim/series/" + which;
  create_group(h5_, "/sim/series");
  create_group(h5_, group);
  for (std::size_t c = 0; c < kSeriesColumns.size(); ++c) {
    std::vector<double> col;
    col.reserve(rows.size());
    for (const auto& r : rows) col.push_back(r[c]);
    const std::string name = kSeriesColumns[c];
    h5_.write(group + "/" + name, col, {{"units", series_column_units(name)}});
  }
  h5_.set_attrs(group, attrs);
}

void SimFileWriter::write_fields(const FieldAverager& fields) {
  create_group(h5_, "/sim/fields");
  const std::vector<hsize_t> fd{static_cast<hsize_t>(fields.nz()), static_cast<hsize_t>(fields.nx())};
  const vision::Attrs fax{{"axes", std::string("z (from the base, up), x (right)")}};
  auto fa = [&](const char* u) {
    vision::Attrs a = fax;
    a.push_back({"units", std::string(u)});
    return a;
  };
  h5_.write("/sim/fields/solid_fraction", fields.solid_fraction().data(), fd, fa("1"));
  h5_.write("/sim/fields/vx_m_s", fields.mean_velocity(0).data(), fd, fa("m/s"));
  h5_.write("/sim/fields/vz_m_s", fields.mean_velocity(2).data(), fd, fa("m/s"));
  h5_.set_attrs("/sim/fields", {{"cell_m", fields.cell_m()},
                                {"samples", fields.samples()},
                                {"definition", std::string("time averages over 20 phases per period, averaged over y")}});
}

void SimFileWriter::flush() { h5_.flush(); }

void SimFileWriter::close() {
  for (auto* a : {snap_t_.get(), snap_z_.get()})
    if (a) a->close();
  for (auto* a : {snap_r_.get(), snap_v_.get(), snap_w_.get()})
    if (a) a->close();
  snap_t_.reset();
  snap_z_.reset();
  snap_r_.reset();
  snap_v_.reset();
  snap_w_.reset();
  h5_.close();
}

// ---------------------------------------------------------------- series

const std::vector<double>& SimSeries::column(const std::string& name) const {
  for (std::size_t c = 0; c < kSeriesColumns.size(); ++c)
    if (name == kSeriesColumns[c]) return columns[c];
  throw Error("simulation series: no column '" + name + "'");
}

SimSeries read_series(const std::string& path, const std::string& which, const std::string& which_option) {
  vision::H5Reader r(path);
  if (!r.exists("/sim/species"))
    throw Error("'" + path + "' is not a shakelab simulation file (no /sim/species)");
  if (which != "period" && which != "sampled")
    throw Error(which_option + " '" + which + "': expected 'period' or 'sampled'");
  const std::string g = "/sim/series/" + which;
  if (!r.exists(g + "/time_s"))
    throw Error("'" + path + "' has no " + g + " (run simulate with --sample-hz for 'sampled')");
  SimSeries s;
  s.which = which;
  for (const char* name : kSeriesColumns) {
    const std::string full = g + "/" + name;
    s.columns.push_back(r.exists(full) ? r.read<double>(full) : std::vector<double>{});
  }
  s.shake_hz = r.attr_double("/sim", "shake_hz");
  s.gamma = r.has_attr("/sim", "gamma") ? r.attr_double("/sim", "gamma") : 0.0;
  return s;
}

}  // namespace shakelab::sim
