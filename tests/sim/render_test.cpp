// Tests of the renderer (libsim/src/render.cpp, sim_file.cpp) and of the commands
// built on it (render, compare, analysis straight from a simulation file).
#include "shakelab/sim/render.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>

#include "make_sim_file.hpp"
#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/profile.hpp"
#include "test_support.hpp"

namespace shakelab::sim {
namespace {

using test::SimSpec;

int scaled(int n) { return std::max(3, static_cast<int>(std::lround(n * test::test_scale()))); }

std::string make_file(const std::string& name, SimSpec s, test::SimData* data = nullptr) {
  const auto path = (test::scratch_dir() / name).string();
  auto d = test::write_sim_file(path, s);
  if (data) *data = std::move(d);
  return path;
}

// Solid fraction of a strip in one pixel column computed from the particle
// positions: the union of the disks' chords on the column's centre line x_c, clipped
// to the strip's rows [row_begin, row_end), as a fraction of the strip height. Also
// returns the number of separate chord intervals (the discretisation bound, below).
std::pair<double, int> analytic_column(const std::vector<vision::Disk>& disks, double xc, double a, double b) {
  std::vector<std::pair<double, double>> iv;
  for (const auto& d : disks) {
    const double dx = xc - d.x_px;
    if (std::fabs(dx) >= d.radius_px) continue;
    const double h = std::sqrt(d.radius_px * d.radius_px - dx * dx);
    const double lo = std::max(a, d.y_px - h), hi = std::min(b, d.y_px + h);
    if (hi > lo) iv.emplace_back(lo, hi);
  }
  std::sort(iv.begin(), iv.end());
  double len = 0;
  int count = 0;
  for (std::size_t i = 0; i < iv.size();) {
    double lo = iv[i].first, hi = iv[i].second;
    std::size_t j = i + 1;
    while (j < iv.size() && iv[j].first <= hi) hi = std::max(hi, iv[j++].second);
    len += hi - lo;
    ++count;
    i = j;
  }
  return {len / (b - a), count};
}

TEST(SimFile, ReadsTheContractLayout) {
  SimSpec s;
  s.frames = 4;
  test::SimData data;
  const auto path = make_file("run.h5", s, &data);
  ASSERT_TRUE(is_simulation_file(path));
  SimFile f(path);
  EXPECT_EQ(f.particle_count(), s.particles);
  EXPECT_EQ(f.frame_count(), 4);
  EXPECT_DOUBLE_EQ(f.fps(), s.fps);
  EXPECT_DOUBLE_EQ(f.header().box_length_m, 0.1);
  EXPECT_EQ(f.header().n_glass + f.header().n_steel, s.particles);
  // F = n pi d^2 / (6 phi L D) with phi = fill.packing_fraction from scene_toml
  // (n spheres of volume pi d^3 / 6 fill a height F d of the L x D cell at phi).
  EXPECT_DOUBLE_EQ(f.header().packing_fraction, 0.5);
  EXPECT_NEAR(f.header().layers(300), 300 * std::numbers::pi * 1e-6 / (6 * 0.5 * 0.1 * 1.2e-3), 1e-9);
  std::vector<float> xyz;
  f.read_positions(3, xyz);
  ASSERT_EQ(xyz.size(), 3u * s.particles);
  for (std::size_t i = 0; i < xyz.size(); ++i) ASSERT_EQ(xyz[i], data.position_m[3 * 300 * 3 + i]);
}

TEST(SimFile, RejectsFilesThatAreNotSimulationsWithClearMessages) {
  const auto dir = test::scratch_dir();
  EXPECT_FALSE(is_simulation_file((dir / "missing.h5").string()));
  {
    vision::H5Writer w((dir / "stack.h5").string());
    w.write("/frames", std::vector<std::uint8_t>(16, 0));
  }
  EXPECT_FALSE(is_simulation_file((dir / "stack.h5").string()));
  try {
    SimFile f((dir / "stack.h5").string());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/sim/species"), std::string::npos) << e.what();
  }
  // A simulation without snapshots cannot be rendered; the message says why.
  SimSpec s;
  s.snapshots = false;
  const auto path = (dir / "nosnap.h5").string();
  test::write_sim_file(path, s);
  try {
    SimRenderer r(path, {});
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--frames-fps"), std::string::npos) << e.what();
  }
}

TEST(RenderOptions, ValidateNamesTheOption) {
  RenderOptions o;
  o.glass = 300;
  try {
    o.validate();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("RenderOptions::glass = 300"), std::string::npos) << e.what();
  }
  SimHeader h;
  h.particle_diameter_m = 1e-3, h.box_length_m = 0.1, h.box_height_m = 0.03, h.box_depth_m = 1.2e-3;
  RenderOptions small;
  small.width_px = 512;
  small.px_per_diameter = 10;  // 100 d need 1008 px
  EXPECT_THROW(make_camera(h, small), Error);
}

TEST(Camera, DefaultIsTenPixelsPerDiameterAcross1016) {
  SimHeader h;
  h.particle_diameter_m = 1e-3, h.box_length_m = 0.1, h.box_height_m = 0.03, h.box_depth_m = 1.2e-3;
  h.amplitude_m = 2e-3;
  const Camera c = make_camera(h, {});
  EXPECT_EQ(c.width_px, 1016);
  EXPECT_DOUBLE_EQ(c.diameter_px, 10.0);
  EXPECT_DOUBLE_EQ(c.column(0.1), 1008.0);
  // Lid at its highest (z = A + H) is wall_px below the top margin; the base plate at
  // its lowest ends margin_px above the bottom.
  EXPECT_DOUBLE_EQ(c.row(h.amplitude_m + h.box_height_m), 8.0 + 3.0);
  EXPECT_GE(c.height_px, c.row(-h.amplitude_m) + 12 + 8);
  EXPECT_LT(c.height_px, c.row(-h.amplitude_m) + 12 + 8 + 1);
}

// The first test: the strip profile of a rendered binary frame equals the
// profile computed from the particle positions, to within the pixel discretisation.
TEST(Render, BinaryStripProfileMatchesParticlePositions) {
  SimSpec s;
  s.particles = 600;
  s.frames = scaled(6);
  test::SimData data;
  const auto path = make_file("run.h5", s, &data);
  RenderOptions o;
  o.binary = true;
  SimRenderer r(path, o);
  const Camera& c = r.camera();
  // A strip 4 d to 8 d above the base at rest: always above the base plate (the base
  // rises at most A = 2.48 d) and among the particles (1.5 d to 12 d above the base).
  const vision::Strip strip = vision::to_pixels({c.diameter_px, c.base_row_px, 6.0, 4.0});
  const int c0 = static_cast<int>(std::ceil(c.column(0))), c1 = static_cast<int>(std::floor(c.column(0.1)));
  vision::Image<std::uint8_t> img;
  std::vector<float> prof(static_cast<std::size_t>(c.width_px));
  double sum_abs = 0, sum_mean_r = 0, sum_mean_a = 0;
  int columns = 0;
  for (int f = 0; f < s.frames; ++f) {
    r.render(f, img);
    vision::strip_profile(img.view(), strip, 1.0f / 255.0f, prof.data());
    std::vector<vision::Disk> disks;
    const float* xyz = data.position_m.data() + static_cast<std::size_t>(f) * s.particles * 3;
    for (int i = 0; i < s.particles; ++i)
      disks.push_back({c.column(xyz[3 * i]), c.row(xyz[3 * i + 2]), 0.5 * c.diameter_px, 255});
    for (int x = c0; x < c1; ++x) {
      const auto [exact, intervals] = analytic_column(disks, x + 0.5, strip.row_begin, strip.row_end);
      const double err = std::fabs(prof[static_cast<std::size_t>(x)] - exact);
      // Pixel discretisation: a pixel is on when its centre (row + 0.5) lies in a
      // chord, so each separate chord interval of length l covers between l - 1 and
      // l + 1 row centres: the column's error is at most (intervals) / (strip rows).
      // 1e-6 is float rounding of the profile.
      ASSERT_LE(err, intervals / static_cast<double>(strip.rows()) + 1e-6)
          << "frame " << f << " column " << x << " intervals " << intervals;
      sum_abs += err;
      sum_mean_r += prof[static_cast<std::size_t>(x)];
      sum_mean_a += exact;
      ++columns;
    }
  }
  // On average the endpoint errors are uniform and cancel: mean |error| per column is
  // far below the worst case, and the mean solid fraction agrees to 0.2 % of the strip
  // (about 10^5 chord ends, each off by a uniform +-0.5 px, over 40 rows: the
  // standard error of the mean is ~1e-4).
  std::cout << "[ measured ] strip of " << strip.rows() << " rows, " << columns << " columns: mean |error| "
            << sum_abs / columns << " (" << sum_abs / columns * strip.rows() << " rows), mean solid fraction "
            << sum_mean_r / columns << " rendered vs " << sum_mean_a / columns << " from positions\n";
  EXPECT_LT(sum_abs / columns, 0.5 / strip.rows());
  EXPECT_NEAR(sum_mean_r / columns, sum_mean_a / columns, 2e-3);
  EXPECT_GT(sum_mean_a / columns, 0.05) << "the strip should hold particles";
}

// The base in rendered frames is where the file says, at every frame: located from
// the pixels alone (binary: whole rows; grey: sub-pixel from the edge row's level).
TEST(Render, BaseIsWhereTheFileSaysAtEveryFrame) {
  SimSpec s;
  s.frames = scaled(40);  // > one drive period at 1000 frames/s and 30 Hz
  const auto path = make_file("run.h5", s);
  SimFile file(path);
  RenderOptions bin;
  bin.binary = true;
  RenderOptions grey;
  grey.noise_sigma = 0;
  grey.edge_px = 1;
  SimRenderer rb(path, bin), rg(path, grey);
  const Camera& c = rb.camera();
  const int c0 = static_cast<int>(std::ceil(c.column(0))), c1 = static_cast<int>(std::floor(c.column(0.1)));
  vision::Image<std::uint8_t> img;
  double moved = 0, worst_bin = 0, worst_grey = 0;
  for (int f = 0; f < s.frames; ++f) {
    const double expect_row = c.row(file.box_z_m()[static_cast<std::size_t>(f)]);
    moved = std::max(moved, std::fabs(expect_row - c.base_row_px));
    // Binary: the first row from the top in which every interior column is on, and
    // stays on for the plate's thickness. Pixel-centre rule: that row's top edge is
    // within half a pixel of the base surface.
    rb.render(f, img);
    int top = -1;
    for (int y = 0; y + bin.base_thickness_px <= img.height() && top < 0; ++y) {
      bool full = true;
      for (int k = 0; k < bin.base_thickness_px && full; ++k)
        for (int x = c0; x < c1 && full; ++x) full = img(x, y + k) == 255;
      if (full) top = y;
    }
    ASSERT_GE(top, 0) << "frame " << f;
    EXPECT_LE(std::fabs(top - expect_row), 0.5 + 1e-9) << "frame " << f;
    // Grey: the edge row is blended in proportion to the area it covers, so summing
    // (I - background) / (container - background) over a window that starts above
    // the edge and ends inside the plate gives (window end - base row).
    rg.render(f, img);
    double est_sum = 0;
    const int y_end = top + 6;  // inside the 12 px plate
    for (int x = c0; x < c1; ++x) {
      double cover = 0;
      for (int y = top - 4; y < y_end; ++y)
        cover += (img(x, y) - grey.background) / static_cast<double>(grey.container - grey.background);
      est_sum += y_end - cover;
    }
    // 8-bit rounding of the edge row: +-0.5 level in 60 levels = 0.008 px.
    EXPECT_NEAR(est_sum / (c1 - c0), expect_row, 0.01) << "frame " << f;
    worst_bin = std::max(worst_bin, std::fabs(top - expect_row));
    worst_grey = std::max(worst_grey, std::fabs(est_sum / (c1 - c0) - expect_row));
  }
  std::cout << "[ measured ] base over " << s.frames << " frames: binary edge within " << worst_bin
            << " px, grey sub-pixel estimate within " << worst_grey << " px of the file's box_z_m\n";
  EXPECT_GT(moved, 20.0) << "the base should move by about A = 2.5 d = 25 px";
}

TEST(Render, NearestSphereIsOnTopAndSpeciesHaveTheirLevels) {
  SimSpec s;
  s.particles = 2;
  s.frames = 1;
  test::SimData data;
  const auto dir = test::scratch_dir();
  const auto path = (dir / "two.h5").string();
  data = test::make_sim_data(s);
  // Two spheres at the same x, z: glass at the back, steel in front.
  data.species = {0, 1};
  data.position_m = {0.05f, 1.0e-3f, 0.01f, 0.05f, 0.2e-3f, 0.01f};
  test::write_sim_file(path, s, data);
  RenderOptions o;
  o.noise_sigma = 0;
  SimRenderer r(path, o);
  vision::Image<std::uint8_t> img;
  r.render(0, img);
  const auto& c = r.camera();
  const int x = static_cast<int>(c.column(0.05)), y = static_cast<int>(c.row(0.01));
  EXPECT_EQ(img(x, y), o.steel);
  // Swap depths: glass in front.
  data.position_m = {0.05f, 0.2e-3f, 0.01f, 0.05f, 1.0e-3f, 0.01f};
  const auto path2 = (dir / "swapped.h5").string();
  test::write_sim_file(path2, s, data);
  SimRenderer r2(path2, o);
  r2.render(0, img);
  EXPECT_EQ(img(x, y), o.glass);
  EXPECT_EQ(img(2, y), o.background);
}

TEST(Render, NoiseIsSeededAndReproducible) {
  SimSpec s;
  s.frames = 3;
  const auto path = make_file("run.h5", s);
  RenderOptions o;
  o.noise_sigma = 5;
  SimRenderer a(path, o), b(path, o);
  vision::Image<std::uint8_t> ia, ib, ic;
  a.render(2, ia);
  b.render(0, ib);
  b.render(2, ib);
  EXPECT_TRUE(std::equal(ia.data(), ia.data() + ia.size(), ib.data())) << "frame 2 must not depend on history";
  o.seed = 2;
  SimRenderer d(path, o);
  d.render(2, ic);
  EXPECT_FALSE(std::equal(ia.data(), ia.data() + ia.size(), ic.data()));
  // The background's spread is the noise sigma (8-bit rounding adds 1/12 level^2,
  // 0.8 % of 25): over 1000 pixels the sample s.d. is within 10 % (its standard
  // error is sigma / sqrt(2000) = 2.2 %).
  double sum = 0, sum2 = 0;
  int n = 0;
  for (int x = 0; x < 5; ++x)
    for (int y = 0; y < 200; ++y) {
      sum += ia(x, y), sum2 += ia(x, y) * ia(x, y);
      ++n;
    }
  const double sd = std::sqrt(sum2 / n - (sum / n) * (sum / n));
  EXPECT_NEAR(sd, 5.0, 0.5);
}

TEST(RenderedSource, RangeRoiAndTimesLikeAMovie) {
  SimSpec s;
  s.frames = 8;
  const auto path = make_file("run.h5", s);
  vision::SourceOptions so;
  so.range = vision::parse_frame_range("2:8:3");
  so.roi = vision::Rect{10, 20, 100, 50};
  RenderedSource src(path, so, {});
  EXPECT_EQ(src.info().kind, "simulation");
  EXPECT_EQ(src.selected_count(), 2);
  EXPECT_EQ(src.width(), 100);
  EXPECT_EQ(src.height(), 50);
  EXPECT_DOUBLE_EQ(src.fps(), 1000.0);
  vision::Frame f;
  ASSERT_TRUE(src.next(f));
  EXPECT_EQ(f.index, 2);
  EXPECT_DOUBLE_EQ(f.time_s, 0.002);
  EXPECT_EQ(f.width(), 100);
  ASSERT_TRUE(src.next(f));
  EXPECT_EQ(f.index, 5);
  EXPECT_FALSE(src.next(f));
  vision::SourceOptions bad;
  bad.roi = vision::Rect{1000, 0, 100, 10};
  EXPECT_THROW(RenderedSource(path, bad, {}), Error);
}

// --------------------------------------------------------------- command line
TEST(RenderCli, RendersAMovieThatReadsBackWithTheSnapshotRate) {
  SimSpec s;
  s.frames = std::max(6, scaled(8));  // the thin copy below takes frames 2:5
  const auto dir = test::scratch_dir();
  const auto path = (dir / "run.h5").string();
  test::write_sim_file(path, s);
  const auto out = (dir / "sim.mkv").string();
  auto r = test::run_cli({"render", path, "-o", out, "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto src = vision::open_movie(out);
  EXPECT_EQ(src->info().frame_count, s.frames);
  EXPECT_EQ(src->width(), 1016);
  EXPECT_NEAR(src->info().stored_fps, 1000.0, 1e-6);
  EXPECT_TRUE(std::filesystem::exists(dir / "sim_camera.txt"));
  // An HDF5 stack carries provenance naming the simulation file.
  const auto h5 = (dir / "sim.h5").string();
  r = test::run_cli({"render", path, "-o", h5, "-q", "--render-binary", "--frames", "0:2"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  vision::H5Reader rd(h5);
  EXPECT_EQ(rd.attr_string("/", "source_file"), path);
  EXPECT_EQ(rd.dims("/frames")[0], 2u);
  // A thin copy of frames 2:5 is a simulation file of its own with those snapshots.
  const auto thin = (dir / "thin.h5").string();
  r = test::run_cli({"render", path, "-o", (dir / "part.mkv").string(), "-q", "--frames", "2:5", "--thin-copy", thin});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  {
    SimFile full(path), part(thin);
    ASSERT_EQ(part.frame_count(), 3);
    EXPECT_EQ(part.species(), full.species());
    EXPECT_DOUBLE_EQ(part.time_s()[0], full.time_s()[2]);
    std::vector<float> a, b;
    full.read_positions(4, a);
    part.read_positions(2, b);
    EXPECT_EQ(a, b);
    EXPECT_FALSE(part.read_snapshot("velocity_m_s", 0, b)) << "velocities only with --thin-velocities";
  }
  // Not a simulation: one clear line, no output.
  r = test::run_cli({"render", h5, "-o", (dir / "x.mkv").string(), "-q"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("not a simulation file"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "x.mkv"));
}

// Analysis commands read a simulation file directly (rendered on the fly), and give
// what they give on the rendered movie.
TEST(AnalysisCli, ProfileAndBinarizeRunOnASimulationFile) {
  SimSpec s;
  s.frames = scaled(8);
  const auto dir = test::scratch_dir();
  const auto path = (dir / "run.h5").string();
  test::write_sim_file(path, s);
  auto r = test::run_cli({"binarize", path, "-o", (dir / "bin.h5").string(), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(vision::H5Reader((dir / "bin.h5").string()).dims("/frames")[0], static_cast<hsize_t>(s.frames));
  r = test::run_cli({"profile", path, "--strip-y", "200:240", "-o", (dir / "direct.h5").string(), "-q", "--no-pictures"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = test::run_cli({"render", path, "-o", (dir / "sim.mkv").string(), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = test::run_cli({"profile", (dir / "sim.mkv").string(), "--strip-y", "200:240", "-o", (dir / "movie.h5").string(), "-q",
                     "--no-pictures"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto a = vision::H5Reader((dir / "direct.h5").string()).read<float>("/profile/mean");
  const auto b = vision::H5Reader((dir / "movie.h5").string()).read<float>("/profile/mean");
  ASSERT_EQ(a.size(), b.size());
  // FFV1 is lossless: the same pixels, so the same profile up to float summation.
  for (std::size_t i = 0; i < a.size(); ++i) ASSERT_NEAR(a[i], b[i], 1e-6) << "column " << i;
  // Render options reach the analysis through the shared input options.
  r = test::run_cli({"profile", path, "--strip-y", "10:20", "--render-width", "516", "-o", (dir / "small.h5").string(),
                     "-q", "--no-pictures"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(vision::H5Reader((dir / "small.h5").string()).read<float>("/profile/mean").size(), 516u);
  r = test::run_cli({"profile", path, "--strip-y", "10:20", "--render-glass", "999", "-o", (dir / "bad.h5").string(), "-q"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--render-glass"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.h5"));
}

TEST(CompareCli, RejectsIrreconcilableRateAndSizeClearly) {
  SimSpec s;
  s.frames = 6;
  const auto dir = test::scratch_dir();
  const auto sim = (dir / "run.h5").string();
  test::write_sim_file(sim, s);
  // An HDF5 stack keeps the rate exactly (Matroska rounds time stamps to 1 ms).
  const auto exp = (dir / "exp.h5").string();
  auto r = test::run_cli({"synth-bed", "-o", exp, "--frames", "6", "--width", "1016", "--height", "360", "--diameter-px",
                          "10", "--fps", "1500", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto out = (dir / "sbs.mkv").string();
  r = test::run_cli({"compare", exp, sim, "-o", out, "-q"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("cannot reconcile frame rates"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("1500"), std::string::npos) << r.output;
  // The experiment's true rate given: an integer multiple (2000 = 2 x 1000) is fine.
  r = test::run_cli({"compare", exp, sim, "-o", out, "-q", "--fps", "2000", "--no-pictures"});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  std::filesystem::remove(out);
  // Size: 100 d at 10 px/d do not fit a 512 px wide experiment.
  const auto narrow = (dir / "narrow.mkv").string();
  r = test::run_cli({"synth-bed", "-o", narrow, "--frames", "6", "--width", "512", "--height", "256", "--fps", "1000", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = test::run_cli({"compare", narrow, sim, "-o", out, "-q", "--particle-diameter-px", "10"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("cannot reconcile frame sizes"), std::string::npos) << r.output;
  r = test::run_cli({"compare", narrow, sim, "-o", out, "-q", "--render-width", "600"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--render-width"), std::string::npos) << r.output;
  for (const auto& name : test::list_dir(dir)) EXPECT_EQ(name.find("sbs"), std::string::npos) << name;
}

TEST(CompareCli, SideBySideMovieProfilesAndDetectedPhase) {
  SimSpec s;
  s.frames = scaled(40);
  s.shake_hz = 27.3;  // synth-bed's default drive
  const auto dir = test::scratch_dir();
  const auto sim = (dir / "run.h5").string();
  test::write_sim_file(sim, s);
  const auto exp = (dir / "exp.mkv").string();
  auto r = test::run_cli({"synth-bed", "-o", exp, "--frames", std::to_string(2 * s.frames), "--width", "1016", "--height",
                          "360", "--diameter-px", "10", "--base-row", "320", "--amplitude-px", "20", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto out = (dir / "sbs.mkv").string();
  r = test::run_cli({"compare", exp, sim, "-o", out, "-q", "--detect-phase", "--overlay", "binary", "--overlay", "profile",
                     "--base-y", "320", "--strip-center-d", "1.5"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto movie = vision::open_movie(out);
  EXPECT_EQ(movie->width(), 1016 * 2 + 8);
  EXPECT_EQ(movie->height(), 360 + 28);
  EXPECT_GE(movie->info().frame_count, s.frames - 2);
  EXPECT_TRUE(std::filesystem::exists(dir / "sbs_profiles.png"));
  // synth-bed's base is at rest_row - A sin(2 pi f t): phase 0. The row-mean shift
  // tracker resolves ~0.1 px of a 20 px stroke; 10 degrees leaves room for the bed's
  // own motion (the standing wave) biasing the row means.
  const auto at = r.output.find("phase ");
  ASSERT_NE(at, std::string::npos) << r.output;
  const double deg = std::stod(r.output.substr(at + 6));
  EXPECT_LT(std::fabs(deg), 10.0) << r.output;
}

}  // namespace
}  // namespace shakelab::sim
