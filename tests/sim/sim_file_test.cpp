// The simulation file's one writer (SimFileWriter) against its readers (SimFile,
// read_series), without the CLI; thin copies; every dataset documented.
#include "shakelab/sim/sim_file.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "make_sim_file.hpp"
#include "shakelab/sim/observables.hpp"
#include "shakelab/vision/error.hpp"
#include "test_support.hpp"

namespace shakelab::sim {
namespace {

namespace fs = std::filesystem;

SimHeader header() {
  SimHeader h;
  h.particle_diameter_m = 2e-3;
  h.box_length_m = 0.2;
  h.box_depth_m = 0.011;
  h.box_height_m = 0.16;
  h.shake_hz = 27.3;
  h.amplitude_m = 3e-3;
  h.gamma = 9;
  h.gravity_m_s2 = 9.81;
  h.periodic_y = true;
  h.seed = 42;
  h.scene_toml = "[fill]\npacking_fraction = 0.55\n";
  return h;
}

// A file with every part: header, 3 snapshots of 4 particles, both series, fields.
std::string write_full(const fs::path& dir, std::vector<float>& pos) {
  const std::string path = (dir / "run.h5").string();
  SimFileWriter w(path, {"test", "scene.toml", 1000.0});
  w.write_header(header(), {0, 1, 1, 0}, {{"complete", std::int64_t{1}}});
  w.begin_snapshots(4, 1000.0, 7, {true, true});
  std::vector<float> v(12, 0.5f), om(12, -1.0f);
  for (int f = 0; f < 3; ++f) {
    for (int i = 0; i < 12; ++i) pos[static_cast<std::size_t>(12 * f + i)] = static_cast<float>(0.01 * f + 0.001 * i);
    w.append_snapshot(f * 1e-3, 1e-4 * f, pos.data() + 12 * f, v.data(), om.data());
  }
  EXPECT_EQ(w.snapshots(), 3);
  std::vector<SeriesRow> rows(2);
  for (std::size_t r = 0; r < rows.size(); ++r)
    for (std::size_t c = 0; c < kSeriesColumns.size(); ++c)
      rows[r][c] = 100.0 * static_cast<double>(r) + static_cast<double>(c);
  w.write_series("period", rows, {{"definition", std::string("test")}});
  w.write_series("sampled", rows, {{"rate_hz", 500.0}});
  const FieldAverager fields(0.2, 0.16, 0.011, 4e-3, 4.19e-9);
  w.write_fields(fields);
  w.close();
  return path;
}

TEST(SimFile, WriterRoundTripsThroughTheReaders) {
  const auto dir = test::scratch_dir();
  std::vector<float> pos(36);
  const std::string path = write_full(dir, pos);
  ASSERT_TRUE(is_simulation_file(path));
  const SimFile f(path);
  const SimHeader& h = f.header();
  EXPECT_EQ(h.particle_diameter_m, 2e-3);
  EXPECT_EQ(h.box_length_m, 0.2);
  EXPECT_EQ(h.shake_hz, 27.3);
  EXPECT_EQ(h.amplitude_m, 3e-3);
  EXPECT_TRUE(h.periodic_y);
  EXPECT_EQ(h.seed, 42);
  EXPECT_EQ(h.n_particles, 4);
  EXPECT_EQ(h.n_glass, 2);
  EXPECT_EQ(h.n_steel, 2);
  EXPECT_DOUBLE_EQ(h.packing_fraction, 0.55);  // parsed back from scene_toml
  ASSERT_EQ(f.frame_count(), 3);
  EXPECT_EQ(f.fps(), 1000.0);
  EXPECT_EQ(f.box_z_m()[2], 2e-4);
  std::vector<float> xyz;
  f.read_positions(2, xyz);
  ASSERT_EQ(xyz.size(), 12u);
  for (int i = 0; i < 12; ++i) EXPECT_EQ(xyz[static_cast<std::size_t>(i)], pos[static_cast<std::size_t>(24 + i)]);
  ASSERT_TRUE(f.read_snapshot("angular_velocity_rad_s", 1, xyz));
  EXPECT_EQ(xyz[5], -1.0f);

  const SimSeries s = read_series(path, "sampled");
  ASSERT_EQ(s.rows(), 2u);
  EXPECT_EQ(s.column("delta_z")[1], 106.0);  // row 1, column 6
  EXPECT_EQ(s.shake_hz, 27.3);
  vision::H5Reader r(path);
  EXPECT_EQ(r.attr_int("/sim/snapshots", "first_frame_index"), 7);
  EXPECT_EQ(r.attr_string("/sim/series/period/energy_ratio", "units"), "1 (E_s / E_g)");
}

TEST(SimFile, EveryDatasetWrittenIsInFormatsMd) {
  const auto dir = test::scratch_dir();
  std::vector<float> pos(36);
  const std::string path = write_full(dir, pos);
  EXPECT_GE(test::hdf5_datasets(path).size(), 10u);
  const auto missing = test::undocumented_datasets(path);
  EXPECT_TRUE(missing.empty()) << "not in docs/formats.md: " << ::testing::PrintToString(missing);
}

TEST(SimFile, ReadSeriesNamesTheProblem) {
  const auto dir = test::scratch_dir();
  std::vector<float> pos(36);
  const std::string path = write_full(dir, pos);
  try {
    read_series(path, "hourly", "--series");
    FAIL() << "accepted an unknown series";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--series 'hourly'"), std::string::npos) << e.what();
  }
  const std::string bare = (dir / "bare.h5").string();
  {
    SimFileWriter w(bare, {"test", "", 0.0});
    w.write_header(header(), {0});
    w.close();
  }
  EXPECT_THROW(read_series(bare, "period"), Error);
  EXPECT_FALSE(SimFile(bare).has_snapshots());
}

// Damaged snapshots are refused when read, naming the dataset, the snapshot, the
// particle and the value (issue 15): a file with NaN or far-away positions, NaN or
// backward times, or infinite velocities never reaches the renderer as pixels.
TEST(SimFile, NonFiniteOrImpossibleSnapshotsAreRefusedNamingTheValue) {
  const auto dir = test::scratch_dir();
  struct Damage {
    const char* name;
    int frame, index;  // in [frames, 4 particles, 3]
    float value;
    bool velocity;
  };
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  const auto write = [&](const std::string& name, const std::vector<double>& times, const Damage* d) {
    const std::string path = (dir / name).string();
    SimFileWriter w(path, {"test", "scene.toml", 1000.0});
    w.write_header(header(), {0, 1, 1, 0}, {{"complete", std::int64_t{1}}});
    w.begin_snapshots(4, 1000.0, 0, {true, false});
    for (int f = 0; f < static_cast<int>(times.size()); ++f) {
      std::vector<float> pos(12), vel(12, 0.1f);
      for (int i = 0; i < 12; ++i) pos[static_cast<std::size_t>(i)] = static_cast<float>(0.01 + 0.001 * i);
      if (d && d->frame == f) (d->velocity ? vel : pos)[static_cast<std::size_t>(d->index)] = d->value;
      w.append_snapshot(times[static_cast<std::size_t>(f)], 0.0, pos.data(), vel.data(), nullptr);
    }
    w.close();
    return path;
  };
  const std::vector<double> ok_times{0, 1e-3, 2e-3};
  {  // the undamaged file reads
    const SimFile f(write("ok.h5", ok_times, nullptr));
    std::vector<float> xyz;
    for (int k = 0; k < 3; ++k) EXPECT_NO_THROW(f.read_positions(k, xyz));
  }
  for (const Damage& d : {Damage{"nan_z.h5", 1, 5, nan, false}, Damage{"far_x.h5", 2, 3, 1e6f, false},
                          Damage{"inf_v.h5", 1, 7, inf, true}}) {
    const SimFile f(write(d.name, ok_times, &d));
    std::vector<float> xyz;
    EXPECT_NO_THROW(f.read_positions(0, xyz)) << d.name;  // other snapshots still read
    try {
      if (d.velocity)
        f.read_snapshot("velocity_m_s", d.frame, xyz);
      else
        f.read_positions(d.frame, xyz);
      ADD_FAILURE() << d.name << " accepted";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(d.velocity ? "/sim/snapshots/velocity_m_s" : "/sim/snapshots/position_m"), std::string::npos) << m;
      EXPECT_NE(m.find("snapshot " + std::to_string(d.frame)), std::string::npos) << m;
      EXPECT_NE(m.find("particle " + std::to_string(d.index / 3)), std::string::npos) << m;
      EXPECT_NE(m.find(d.value == 1e6f ? "1e+06" : (std::isnan(d.value) ? "nan" : "inf")), std::string::npos) << m;
    }
  }
  for (const auto& [name, times] : std::vector<std::pair<std::string, std::vector<double>>>{
           {"nan_t.h5", {0, std::nan(""), 2e-3}}, {"back_t.h5", {0, 2e-3, 1e-3}}}) {
    const std::string path = write(name, times, nullptr);
    try {
      const SimFile f(path);
      ADD_FAILURE() << name << " accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("/sim/snapshots/time_s[" + std::string(name == "nan_t.h5" ? "1" : "2") + "]"),
                std::string::npos)
          << e.what();
    }
  }
}

TEST(SimFile, ThinCopyKeepsTheFramesAndNumbersThem) {
  const auto dir = test::scratch_dir();
  std::vector<float> pos(36);
  const SimFile full(write_full(dir, pos));
  const std::string thin = (dir / "thin.h5").string();
  write_thin_copy(full, thin, 1, 3, /*velocities=*/true, {"test", full.path(), 1000.0});
  const SimFile t(thin);
  ASSERT_EQ(t.frame_count(), 2);
  EXPECT_EQ(t.time_s()[0], 1e-3);
  std::vector<float> a, b;
  full.read_positions(2, a);
  t.read_positions(1, b);
  EXPECT_EQ(a, b);
  EXPECT_TRUE(t.read_snapshot("velocity_m_s", 0, b));
  EXPECT_FALSE(t.read_snapshot("angular_velocity_rad_s", 0, b));
  vision::H5Reader r(thin);
  EXPECT_EQ(r.attr_int("/sim/snapshots", "first_frame_index"), 8);  // 7 + 1
  EXPECT_EQ(r.attr_string("/sim", "thin_copy_of"), full.path());
  EXPECT_TRUE(test::undocumented_datasets(thin).empty());
}

TEST(SimFile, TestFilesComeFromTheSameWriter) {
  const auto dir = test::scratch_dir();
  test::SimSpec spec;
  spec.frames = 3;
  spec.particles = 5;
  const std::string path = (dir / "made.h5").string();
  const auto data = test::write_sim_file(path, spec);
  const SimFile f(path);
  EXPECT_EQ(f.frame_count(), 3);
  std::vector<float> xyz;
  f.read_positions(1, xyz);
  for (int i = 0; i < 15; ++i)
    EXPECT_EQ(xyz[static_cast<std::size_t>(i)], data.position_m[static_cast<std::size_t>(15 + i)]);
}

}  // namespace
}  // namespace shakelab::sim
