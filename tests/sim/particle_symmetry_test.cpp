// Tests for libsim/src/particle_symmetry.cpp and, through it, the granular-bed
// signals of libvision/src/symmetry.cpp (issue 16): rendered simulation files whose
// class is known, analysed from the images and from the particles.
//
// Cases: the shared real simulation of a standing f/2 wave (sim_uw_period2, skipped
// when absent), and manufactured scenes (granular_scenes.hpp): a bouncing bed, a
// gas, a wave beside a gas, a wave under a sparse gas, a wave through a noisy lit
// render. In each, the particle truth must give the class the scene was made with,
// and the image analysis must agree with the truth in >= 80 % of the columns (the
// issue's "done" criterion).
#include "shakelab/sim/particle_symmetry.hpp"

#include <gtest/gtest.h>

#include <filesystem>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "granular_scenes.hpp"
#include "shakelab/sim/render.hpp"
#include "shakelab/vision/error.hpp"
#include "test_support.hpp"

namespace ss = shakelab::sim;
namespace sv = shakelab::vision;
namespace st = shakelab::test;
using sv::TemporalClass;

namespace {

std::string dump(const ss::SimulationSymmetry& a) {
  std::ostringstream os;
  os << "agreement " << a.agreement << "\n image: " << sv::summarize(a.image, a.diameter_px)
     << "\n truth: " << sv::summarize(a.truth.result, a.diameter_px) << "\n";
  for (std::size_t c = 0; c < a.image.columns.size(); ++c) {
    const auto& i = a.image.columns[c];
    const auto& t = a.truth.result.columns[c];
    char buf[240];
    std::snprintf(buf, sizeof buf,
                  "  col %3zu x %4d  image %-12s S1 %6.2f S2 %6.2f ph %5.2f mot %6.2f | truth %-12s S1 %6.2f S2 %6.2f "
                  "ph %5.2f mot %6.2f\n",
                  c, i.begin_px, sv::to_string(i.cls), i.similarity_1, i.similarity_2, i.power_half, i.bed_motion_px,
                  sv::to_string(t.cls), t.similarity_1, t.similarity_2, t.power_half, t.bed_motion_px);
    os << buf;
  }
  return os.str();
}

double fraction_of(const sv::SymmetryResult& r, TemporalClass c) {
  int k = 0;
  for (const auto& m : r.columns) k += m.cls == c;
  return r.columns.empty() ? 0.0 : static_cast<double>(k) / r.columns.size();
}

// A 40 d x 5.5 d x 30 d cell at 10 px per diameter, f = 20 Hz, 1000 frames/s, 12
// periods (600 frames: the method needs 10; the shared case has 12).
st::GranularScene base_scene(st::GranularPart left, st::GranularPart right, double split_d) {
  st::GranularScene sc;
  sc.box.length_d = 40;
  sc.box.depth_d = 5.5;
  sc.box.height_d = 30;
  sc.box.shake_hz = 20;
  sc.box.fps = 1000;
  sc.box.frames = 600;
  sc.box.gamma = 3;
  sc.box.steel_fraction = 0.5;
  sc.box.seed = st::test_seed(16);
  sc.left = left;
  sc.right = right;
  sc.split_d = split_d;
  return sc;
}

ss::RenderOptions render_10px() {
  ss::RenderOptions r;
  r.width_px = 416;  // 40 d at 10 px/d plus the 8 px margins
  return r;
}

ss::SimulationSymmetry analyse(const st::GranularScene& sc, const ss::RenderOptions& render, bool line_density) {
  const auto dir = st::scratch_dir();
  const std::string path = (dir / "scene.h5").string();
  st::write_granular_file(path, sc);
  sv::SymmetryOptions o;
  o.column_px = 10;  // one diameter
  o.bed_line_density = line_density;
  const auto a = ss::analyse_simulation(path, render, o);
  std::printf("%s (bed weight %s): agreement with the particles %.2f\n",
              ::testing::UnitTest::GetInstance()->current_test_info()->name(), line_density ? "line" : "coverage",
              a.agreement);
  return a;
}

// Every case holds for both bed weights (SymmetryOptions::bed_line_density): the
// covered fraction of each row, and the line-of-sight density -ln(1 - c).
class BedWeight : public ::testing::TestWithParam<bool> {};

}  // namespace

TEST_P(BedWeight, BouncingBedIsPeriod1ByParticlesAndImages) {
  const auto a = analyse(base_scene(st::GranularPart::kBounce, st::GranularPart::kBounce, 0), render_10px(), GetParam());
  ASSERT_TRUE(a.image.determined) << dump(a);
  // Truth by construction: an inelastic bed at Gamma = 3 repeats every period.
  EXPECT_GE(fraction_of(a.truth.result, TemporalClass::kPeriod1), 0.95) << dump(a);
  EXPECT_GE(fraction_of(a.image, TemporalClass::kPeriod1), 0.8) << dump(a);
  EXPECT_GE(a.agreement, 0.8) << dump(a);
}

TEST_P(BedWeight, GasIsAsynchronousByParticlesAndImages) {
  auto sc = base_scene(st::GranularPart::kGas, st::GranularPart::kGas, 0);
  sc.layers = 1;  // a dilute gas: ~130 grains over the cell's height
  const auto a = analyse(sc, render_10px(), GetParam());
  ASSERT_TRUE(a.image.determined) << dump(a);
  EXPECT_GE(fraction_of(a.truth.result, TemporalClass::kAsynchronous), 0.95) << dump(a);
  EXPECT_GE(fraction_of(a.image, TemporalClass::kAsynchronous), 0.8) << dump(a);
  EXPECT_GE(a.agreement, 0.8) << dump(a);
}

TEST_P(BedWeight, WaveBesideGasIsPeriod2BesideAsynchronous) {
  auto sc = base_scene(st::GranularPart::kGas, st::GranularPart::kWave, 10);
  sc.wave_length_d = 30;
  const auto a = analyse(sc, render_10px(), GetParam());
  ASSERT_TRUE(a.image.determined) << dump(a);
  EXPECT_GE(a.agreement, 0.8) << dump(a);
  // Class of each side, away from the boundary (the truth window is 5 d wide).
  for (std::size_t c = 0; c < a.image.columns.size(); ++c) {
    const double x_d = (a.image.columns[c].begin_px + 5) / a.diameter_px;
    if (x_d < 7) {
      EXPECT_EQ(a.truth.result.columns[c].cls, TemporalClass::kAsynchronous) << c << "\n" << dump(a);
    }
    if (x_d > 13) {
      EXPECT_EQ(a.truth.result.columns[c].cls, TemporalClass::kPeriod2) << c << "\n" << dump(a);
    }
  }
}

TEST_P(BedWeight, WaveUnderASparseGasIsPeriod2) {
  auto sc = base_scene(st::GranularPart::kWave, st::GranularPart::kWave, 0);
  sc.gas_above = 40;  // one grain per diameter of cell length, flying 10-30 d up
  const auto a = analyse(sc, render_10px(), GetParam());
  ASSERT_TRUE(a.image.determined) << dump(a);
  EXPECT_GE(fraction_of(a.truth.result, TemporalClass::kPeriod2), 0.9) << dump(a);
  EXPECT_GE(fraction_of(a.image, TemporalClass::kPeriod2), 0.8) << dump(a);
  EXPECT_GE(a.agreement, 0.8) << dump(a);
}

TEST_P(BedWeight, WaveThroughANoisyLitRenderIsPeriod2) {
  auto sc = base_scene(st::GranularPart::kWave, st::GranularPart::kWave, 0);
  sc.gas_above = 20;
  auto render = render_10px();
  render.noise_sigma = 8;     // 3 % of full scale per pixel
  render.gradient_x = 0.25;   // uneven lighting across and up the cell
  render.gradient_z = 0.15;
  render.edge_px = 2;         // blurred grain edges
  const auto a = analyse(sc, render, GetParam());
  ASSERT_TRUE(a.image.determined) << dump(a);
  EXPECT_GE(fraction_of(a.image, TemporalClass::kPeriod2), 0.8) << dump(a);
  EXPECT_GE(a.agreement, 0.8) << dump(a);
}

// The shared real simulation (SOURCE.md): a standing f/2 wave of grains over the
// whole cell. >= 80 % of the columns period-2 from the images; the others within two
// columns of a node (a column where the particles' f/2 line holds < half_line of
// the power or the particles do not call it period-2) or undetermined.
TEST_P(BedWeight, SharedRealWaveIsPeriod2) {
  const auto path = st::shared_data("sim_uw_period2/uw_period2.h5");
  if (path.empty()) GTEST_SKIP() << "shared data sim_uw_period2/uw_period2.h5 is absent";
  sv::SymmetryOptions o;
  o.column_px = 10;
  o.bed_line_density = GetParam();
  const auto a = ss::analyse_simulation(path.string(), ss::RenderOptions{}, o);
  ASSERT_TRUE(a.image.determined) << dump(a);
  const auto& img = a.image.columns;
  const auto& tr = a.truth.result.columns;
  const int nc = static_cast<int>(img.size());
  std::vector<char> node(static_cast<std::size_t>(nc), 0);
  for (int c = 0; c < nc; ++c)
    node[c] = tr[c].raw_cls != TemporalClass::kPeriod2 || tr[c].power_half < o.half_line;
  int p2 = 0, bad = 0;
  for (int c = 0; c < nc; ++c) {
    if (img[c].cls == TemporalClass::kPeriod2) {
      ++p2;
      continue;
    }
    bool near = img[c].cls == TemporalClass::kUndetermined;
    for (int k = std::max(0, c - 2); k <= std::min(nc - 1, c + 2); ++k) near = near || node[k];
    if (!near) ++bad;
    EXPECT_TRUE(near) << "column " << c << " is " << sv::to_string(img[c].cls) << ", not near a node\n" << dump(a);
  }
  EXPECT_GE(static_cast<double>(p2) / nc, 0.8) << dump(a);
  EXPECT_GE(fraction_of(a.truth.result, TemporalClass::kPeriod2), 0.8) << dump(a);
  EXPECT_GE(a.agreement, 0.8) << dump(a);
  std::printf("shared wave (bed weight %s): %d of %d columns period-2 from images, agreement with particles %.2f\n",
              GetParam() ? "line" : "coverage", p2, nc, a.agreement);
}

INSTANTIATE_TEST_SUITE_P(ParticleSymmetry, BedWeight, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& i) { return i.param ? "Line" : "Coverage"; });

TEST(ParticleSymmetry, TruthWindowIsValidated) {
  ss::ParticleSymmetryOptions po;
  po.window_d = -1;
  try {
    po.validate();
    FAIL() << "no error";
  } catch (const shakelab::Error& e) {
    EXPECT_NE(std::string(e.what()).find("window_d"), std::string::npos) << e.what();
  }
}

// One species alone: steel renders darker than the background, so a one-sided
// threshold ("solid: brighter than Otsu's level") would count the empty box as solid
// and the steel as empty (docs/fidelity.md section 14, a steel-only bed read as a
// dense cluster filling the box). Steel alone must be judged like the mixture.
TEST_P(BedWeight, SteelOnlyBouncingBedIsPeriod1ByImages) {
  auto sc = base_scene(st::GranularPart::kBounce, st::GranularPart::kBounce, 0);
  sc.box.steel_fraction = 1;
  const auto a = analyse(sc, render_10px(), GetParam());
  ASSERT_TRUE(a.image.determined) << dump(a);
  EXPECT_TRUE(a.options.two_sided);
  EXPECT_GE(fraction_of(a.truth.result, TemporalClass::kPeriod1), 0.95) << dump(a);
  EXPECT_GE(fraction_of(a.image, TemporalClass::kPeriod1), 0.8) << dump(a);
  EXPECT_GE(a.agreement, 0.8) << dump(a);
}

// The same steel-only bed through `shakelab patterns`: its profiles must see a bed
// at the base and an empty box above it (the bouncing bed's label), not a box full
// of solid.
TEST(ParticleSymmetryCli, SteelOnlyBedIsABouncingBedForPatterns) {
  const auto dir = st::scratch_dir();
  const std::string sim = (dir / "steel.h5").string(), out = (dir / "pat.h5").string();
  auto sc = base_scene(st::GranularPart::kBounce, st::GranularPart::kBounce, 0);
  sc.box.steel_fraction = 1;
  st::write_granular_file(sim, sc);
  const auto r = st::run_cli({"patterns", sim, "--render-width", "416", "-o", out, "--no-pictures", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("BB"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("cluster"), std::string::npos) << r.output;
  sv::H5Reader h5(out);
  // Each column's time-mean profile (bins of d/2 above the base) holds the bed (3
  // layers lifted at most ~3 d by the Gamma = 3 flight) and nothing from 15 d up to
  // the lid: the box above the bed is empty in every frame. The first and last
  // columns also hold the side walls' edges (container grey, solid for the two-sided
  // threshold as in a mixture), so only the inner columns are checked.
  const auto dims = h5.dims("/patterns/profile");
  ASSERT_EQ(dims.size(), 2u);
  ASSERT_GE(dims[0], 10u);
  const auto prof = h5.read<float>("/patterns/profile");
  const auto peak = h5.read<float>("/patterns/peak_fraction");
  for (hsize_t c = 1; c + 1 < dims[0]; ++c) {
    EXPECT_GE(peak[c], 0.5f) << "column " << c;
    float above = 0;
    for (hsize_t b = 30; b < dims[1]; ++b) above = std::max(above, prof[c * dims[1] + b]);
    EXPECT_LT(above, 0.05f) << "column " << c;
  }
}

// End to end: `shakelab symmetry` on a simulation file prints the truth line with
// the agreement and writes the truth and the bed signals beside the image measures.
TEST(ParticleSymmetryCli, SimulationInputReportsAgreementWithTheParticles) {
  const auto dir = st::scratch_dir();
  const std::string sim = (dir / "bounce.h5").string(), out = (dir / "sym.h5").string();
  st::write_granular_file(sim, base_scene(st::GranularPart::kBounce, st::GranularPart::kBounce, 0));
  const auto r = st::run_cli({"symmetry", sim, "--render-width", "416", "--column-d", "1", "-o", out, "--no-pictures",
                              "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("period-1 bed for x in 0\xE2\x80\x93" "40 d"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("particle truth: period-1 bed"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("agree in 100 % of columns"), std::string::npos) << r.output;
  sv::H5Reader h5(out);
  EXPECT_EQ(h5.read<std::int8_t>("/symmetry/particles/class").size(), 40u);  // 400 px cell in 10 px columns
  EXPECT_DOUBLE_EQ(h5.attr_double("/symmetry/particles", "agreement"), 1.0);
  EXPECT_EQ(h5.dims("/symmetry/signals/bed_com_height_px"), (std::vector<hsize_t>{600, 40}));
  EXPECT_EQ(h5.dims("/symmetry/particles/com_height_px"), (std::vector<hsize_t>{600, 40}));
  EXPECT_EQ(h5.attr_string("/symmetry", "base_frame"), "box");
  EXPECT_EQ(h5.attr_string("/symmetry", "deciding_signal"), "bed_com_height_px");
  EXPECT_EQ(h5.attr_int("/symmetry", "two_sided"), 1);
  // A 5.5 d deep cell: grains lie behind one another, so --bed-weight auto weighs
  // rows by the line-of-sight density (docs/symmetry.md, "Bed signals").
  EXPECT_EQ(h5.attr_string("/symmetry", "bed_weight"), "line");
  for (const auto& name : st::list_dir(dir)) EXPECT_EQ(name.find(".partial"), std::string::npos) << name;
}

// --bed-weight: the weight asked for is used and recorded; a bad value fails
// naming the option, and a cell one grain deep gets the covered fraction.
TEST(ParticleSymmetryCli, BedWeightIsChosenByDepthAndCanBeForced) {
  const auto dir = st::scratch_dir();
  const std::string sim = (dir / "bounce.h5").string(), out = (dir / "sym.h5").string();
  auto sc = base_scene(st::GranularPart::kBounce, st::GranularPart::kBounce, 0);
  st::write_granular_file(sim, sc);
  auto r = st::run_cli({"symmetry", sim, "--render-width", "416", "--bed-weight", "coverage", "-o", out,
                        "--no-pictures", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(sv::H5Reader(out).attr_string("/symmetry", "bed_weight"), "coverage");
  r = st::run_cli({"symmetry", sim, "--bed-weight", "depth", "-o", out, "--no-pictures", "-q"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--bed-weight"), std::string::npos) << r.output;
  sc.box.depth_d = 1.2;  // a quasi-2D cell: a row's coverage is its density
  const std::string thin = (dir / "thin.h5").string();
  st::write_granular_file(thin, sc);
  r = st::run_cli({"symmetry", thin, "--render-width", "416", "-o", out, "--no-pictures", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(sv::H5Reader(out).attr_string("/symmetry", "bed_weight"), "coverage");
}

// --cell-depth-d (docs/symmetry.md, "Bed signals"): a movie rendered from a 5.5 d
// deep cell, analysed in the container frame (--follow-base) with its depth given,
// is weighed by the line-of-sight density under --bed-weight auto as the simulation
// file it was rendered from is, and gets the same classes; given 1 d it is weighed
// by coverage, and without the option too (as before the option existed). Footage
// here is the rendered stack's pixels and rate without the depth `render` records;
// the rendered stack itself carries its depth (/frames cell_depth_d), used when the
// option is left out and checked against it when given.
TEST(ParticleSymmetryCli, MovieOfADeepCellIsWeighedByItsGivenDepth) {
  const auto dir = st::scratch_dir();
  const std::string sim = (dir / "wave.h5").string(), rendered = (dir / "wave_rendered.h5").string(),
                    movie = (dir / "wave_movie.h5").string();
  auto sc = base_scene(st::GranularPart::kGas, st::GranularPart::kWave, 10);
  sc.wave_length_d = 30;
  st::write_granular_file(sim, sc);
  auto r = st::run_cli({"render", sim, "--render-width", "416", "-o", rendered, "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  {
    const sv::H5Reader in(rendered);
    EXPECT_DOUBLE_EQ(in.attr_double("/frames", "cell_depth_d"), 5.5);
    std::vector<hsize_t> dims;
    const auto px = in.read<std::uint8_t>("/frames", &dims);
    sv::H5Writer out(movie);
    out.write("/frames", px.data(), dims, {{"fps", in.attr_double("/frames", "fps")}});
    out.close();
  }
  const std::string from_sim = (dir / "sim_sym.h5").string();
  r = st::run_cli({"symmetry", sim, "--render-width", "416", "--column-d", "1", "-o", from_sim, "--no-pictures", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::printf("simulation file: %s", r.output.c_str());
  sv::H5Reader hs(from_sim);
  ASSERT_EQ(hs.attr_string("/symmetry", "bed_weight"), "line");
  EXPECT_DOUBLE_EQ(hs.attr_double("/symmetry", "cell_depth_d"), 5.5);
  EXPECT_EQ(hs.attr_string("/symmetry", "cell_depth_source"), "simulation file");
  const auto sim_class = hs.read<std::int8_t>("/symmetry/class");
  // The movie as an experiment's footage: the cell between the walls (x 8..408 px),
  // 10 px grains, steel and glass on grey, the drive given, the base found per frame.
  const auto movie_run = [&](const std::string& out, std::vector<std::string> extra) {
    std::vector<std::string> args{"symmetry", movie, "--roi", "8,0,400," + std::to_string(sv::H5Reader(movie).dims("/frames")[1]),
                                  "--particle-diameter-px", "10", "--column-d", "1", "--two-sided", "--shake-hz", "20",
                                  "--follow-base", "-o", out, "--no-pictures", "-q"};
    args.insert(args.end(), extra.begin(), extra.end());
    return st::run_cli(args);
  };
  const std::string deep = (dir / "deep.h5").string(), thin = (dir / "thin.h5").string(),
                    none = (dir / "none.h5").string(), line = (dir / "line.h5").string();
  r = movie_run(deep, {"--cell-depth-d", "5.5"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::printf("movie, --cell-depth-d 5.5: %s", r.output.c_str());
  sv::H5Reader hd(deep);
  EXPECT_EQ(hd.attr_string("/symmetry", "bed_weight"), "line");
  EXPECT_DOUBLE_EQ(hd.attr_double("/symmetry", "cell_depth_d"), 5.5);
  EXPECT_EQ(hd.attr_string("/symmetry", "cell_depth_source"), "given");
  // The same classes as the simulation file's, column by column, but for at most one
  // column at the gas-wave boundary (x = 10 d): there the class turns on the base row
  // to a fraction of a px, detected in each frame here and recorded in the simulation
  // file (which also masks the lid).
  const auto movie_class = hd.read<std::int8_t>("/symmetry/class");
  ASSERT_EQ(movie_class.size(), sim_class.size());
  int differ = 0;
  for (std::size_t c = 0; c < sim_class.size(); ++c) {
    differ += movie_class[c] != sim_class[c];
    if (std::abs(c + 0.5 - 10) > 1.5) {
      EXPECT_EQ(movie_class[c], sim_class[c]) << "column " << c;
    }
  }
  EXPECT_LE(differ, 1);
  std::printf("classes of the movie (line weight) differ from the simulation file's in %d of %zu columns\n", differ,
              sim_class.size());
  r = movie_run(line, {"--bed-weight", "line"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(sv::H5Reader(line).read<float>("/symmetry/signals/bed_com_height_px"),
            hd.read<float>("/symmetry/signals/bed_com_height_px"));
  r = movie_run(thin, {"--cell-depth-d", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::printf("movie, --cell-depth-d 1: %s", r.output.c_str());
  sv::H5Reader ht(thin);
  EXPECT_EQ(ht.attr_string("/symmetry", "bed_weight"), "coverage");
  EXPECT_DOUBLE_EQ(ht.attr_double("/symmetry", "cell_depth_d"), 1.0);
  {
    const auto thin_class = ht.read<std::int8_t>("/symmetry/class");
    int d = 0;
    for (std::size_t c = 0; c < sim_class.size(); ++c) d += thin_class[c] != sim_class[c];
    std::printf("classes of the movie (coverage weight) differ from the simulation file's in %d columns\n", d);
  }
  // The weight reaches the bed signals: coverage and line differ.
  EXPECT_NE(ht.read<float>("/symmetry/signals/bed_com_height_px"), hd.read<float>("/symmetry/signals/bed_com_height_px"));
  r = movie_run(none, {});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  sv::H5Reader hn(none);
  EXPECT_EQ(hn.attr_string("/symmetry", "bed_weight"), "coverage");
  EXPECT_FALSE(hn.has_attr("/symmetry", "cell_depth_d"));
  EXPECT_EQ(hn.read<float>("/symmetry/signals/bed_com_height_px"), ht.read<float>("/symmetry/signals/bed_com_height_px"));
  // The rendered stack: its recorded depth picks the line weight without the option,
  // the same signals as the footage given 5.5 d; a depth given against it is refused.
  const std::string meta = (dir / "meta.h5").string();
  auto rendered_run = [&](const std::string& out, std::vector<std::string> extra) {
    std::vector<std::string> args{"symmetry", rendered, "--roi",
                                  "8,0,400," + std::to_string(sv::H5Reader(rendered).dims("/frames")[1]), "--particle-diameter-px", "10", "--column-d", "1", "--two-sided", "--shake-hz", "20",
                                  "--follow-base", "-o", out, "--no-pictures", "-q"};
    args.insert(args.end(), extra.begin(), extra.end());
    return st::run_cli(args);
  };
  r = rendered_run(meta, {});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  sv::H5Reader hm(meta);
  EXPECT_EQ(hm.attr_string("/symmetry", "bed_weight"), "line");
  EXPECT_DOUBLE_EQ(hm.attr_double("/symmetry", "cell_depth_d"), 5.5);
  EXPECT_EQ(hm.attr_string("/symmetry", "cell_depth_source"), "movie metadata");
  EXPECT_EQ(hm.read<float>("/symmetry/signals/bed_com_height_px"), hd.read<float>("/symmetry/signals/bed_com_height_px"));
  r = rendered_run((dir / "refused.h5").string(), {"--cell-depth-d", "3"});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("--cell-depth-d 3 disagrees with the cell depth recorded in"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("(movie metadata), 5.5 d"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "refused.h5"));
}

// --cell-depth-d is checked before any frame is read: a value that is not a positive
// finite number is refused naming the option and the value, and so is one that
// disagrees with a simulation file's recorded depth (naming both); one within 1 % of
// it is taken (the recorded depth is used). `patterns` takes the same option and
// records the weight and the depth on /patterns.
TEST(ParticleSymmetryCli, CellDepthIsCheckedAndRecordedByPatterns) {
  const auto dir = st::scratch_dir();
  const std::string sim = (dir / "bounce.h5").string(), movie = (dir / "bounce_movie.h5").string(),
                    out = (dir / "out.h5").string();
  st::write_granular_file(sim, base_scene(st::GranularPart::kBounce, st::GranularPart::kBounce, 0));
  for (const std::string cmd : {"symmetry", "patterns"}) {
    for (const std::string bad : {"0", "-2", "nan", "inf", "5.5d", ""}) {
      const auto r = st::run_cli({cmd, sim, "--cell-depth-d", bad, "-o", out, "--no-pictures", "-q"});
      EXPECT_NE(r.exit_code, 0) << cmd << " " << bad;
      EXPECT_NE(r.output.find("--cell-depth-d"), std::string::npos) << r.output;
      if (!bad.empty()) {
        EXPECT_NE(r.output.find("'" + bad + "'"), std::string::npos) << r.output;
      }
    }
    const auto r = st::run_cli({cmd, sim, "--cell-depth-d", "3", "-o", out, "--no-pictures", "-q"});
    EXPECT_NE(r.exit_code, 0);
    EXPECT_NE(r.output.find("--cell-depth-d 3 disagrees"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("5.5 d"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find(sim), std::string::npos) << r.output;
  }
  // 5.52 is within 1 % of 5.5: the file's depth is used and recorded.
  auto r = st::run_cli({"patterns", sim, "--render-width", "416", "--cell-depth-d", "5.52", "-o", out, "--no-pictures",
                        "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  {
    sv::H5Reader h5(out);
    EXPECT_EQ(h5.attr_string("/patterns", "bed_weight"), "line");
    EXPECT_DOUBLE_EQ(h5.attr_double("/patterns", "cell_depth_d"), 5.5);
    EXPECT_EQ(h5.attr_string("/patterns", "cell_depth_source"), "simulation file");
    // The depth-aware profiles the line weight brings: the line-density profile of the
    // coverage profile's shape, and one phase-resolved peak density per column, both
    // finite and non-negative (a bouncing bed: some density in every column).
    ASSERT_TRUE(h5.exists("/patterns/line_density_profile"));
    EXPECT_EQ(h5.dims("/patterns/line_density_profile"), h5.dims("/patterns/profile"));
    const auto peak = h5.read<float>("/patterns/phase_peak_line_density");
    ASSERT_EQ(peak.size(), h5.dims("/patterns/profile")[0]);
    for (float v : peak) {
      EXPECT_TRUE(std::isfinite(v));
      EXPECT_GT(v, 0.f);
    }
  }
  // The rendered stack records its depth (/frames cell_depth_d): used without the
  // option and by a given depth within 1 % of it; a depth far from it is refused.
  r = st::run_cli({"render", sim, "--render-width", "416", "-o", movie, "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto movie_patterns = [&](const std::string& in, std::vector<std::string> extra) {
    std::vector<std::string> args{"patterns", in, "--particle-diameter-px", "10", "--follow-base", "--shake-hz", "20",
                                  "-o", out, "--no-pictures", "-q"};
    args.insert(args.end(), extra.begin(), extra.end());
    return st::run_cli(args);
  };
  for (const auto& extra : std::vector<std::vector<std::string>>{{}, {"--cell-depth-d", "5.5"}}) {
    r = movie_patterns(movie, extra);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    sv::H5Reader h5(out);
    EXPECT_EQ(h5.attr_string("/patterns", "bed_weight"), "line");
    EXPECT_DOUBLE_EQ(h5.attr_double("/patterns", "cell_depth_d"), 5.5);
    EXPECT_EQ(h5.attr_string("/patterns", "cell_depth_source"), "movie metadata");
  }
  // The same stack named with its dataset ("x.h5:/frames") keeps its recorded depth.
  r = movie_patterns(movie + ":/frames", {});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  {
    sv::H5Reader h5(out);
    EXPECT_EQ(h5.attr_string("/patterns", "bed_weight"), "line");
    EXPECT_EQ(h5.attr_string("/patterns", "cell_depth_source"), "movie metadata");
  }
  r = movie_patterns(movie, {"--cell-depth-d", "1"});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("--cell-depth-d 1 disagrees"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("(movie metadata), 5.5 d"), std::string::npos) << r.output;
  // Footage with no recorded depth (the same pixels and rate): the given depth, or
  // coverage without one.
  const std::string footage = (dir / "footage.h5").string();
  {
    const sv::H5Reader in(movie);
    std::vector<hsize_t> dims;
    const auto px = in.read<std::uint8_t>("/frames", &dims);
    sv::H5Writer w(footage);
    w.write("/frames", px.data(), dims, {{"fps", in.attr_double("/frames", "fps")}});
    w.close();
  }
  for (const std::string depth : {"5.5", "1"}) {
    r = movie_patterns(footage, {"--cell-depth-d", depth});
    ASSERT_EQ(r.exit_code, 0) << r.output;
    sv::H5Reader h5(out);
    EXPECT_EQ(h5.attr_string("/patterns", "bed_weight"), depth == "1" ? "coverage" : "line");
    EXPECT_DOUBLE_EQ(h5.attr_double("/patterns", "cell_depth_d"), std::stod(depth));
    EXPECT_EQ(h5.attr_string("/patterns", "cell_depth_source"), "given");
  }
  r = movie_patterns(footage, {});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  sv::H5Reader h5(out);
  EXPECT_EQ(h5.attr_string("/patterns", "bed_weight"), "coverage");
  EXPECT_FALSE(h5.has_attr("/patterns", "cell_depth_d"));
  EXPECT_FALSE(h5.exists("/patterns/line_density_profile"));  // coverage: no depth-aware profiles
  EXPECT_FALSE(h5.exists("/patterns/phase_peak_line_density"));
}

// A movie in a format without attributes (.mkv) takes its depth from the camera sidecar
// `render` writes beside it (NAME_camera.txt, line cell_depth_d); a depth far from it is
// refused naming the sidecar, a sidecar whose depth is not a number is refused naming
// it, and without the sidecar the movie's depth is unknown (coverage).
TEST(ParticleSymmetryCli, AnMkvMovieTakesItsDepthFromItsCameraSidecar) {
  const auto dir = st::scratch_dir();
  const std::string sim = (dir / "bounce.h5").string(), movie = (dir / "bounce.mkv").string(),
                    sidecar = (dir / "bounce_camera.txt").string(), out = (dir / "out.h5").string();
  st::write_granular_file(sim, base_scene(st::GranularPart::kBounce, st::GranularPart::kBounce, 0));
  auto r = st::run_cli({"render", sim, "--render-width", "416", "-o", movie, "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  ASSERT_TRUE(std::filesystem::exists(sidecar));
  const auto run = [&](std::vector<std::string> extra) {
    std::vector<std::string> args{"patterns", movie, "--particle-diameter-px", "10", "--follow-base", "--shake-hz", "20",
                                  "-o", out, "--no-pictures", "-q"};
    args.insert(args.end(), extra.begin(), extra.end());
    return st::run_cli(args);
  };
  for (const auto& extra : std::vector<std::vector<std::string>>{{}, {"--cell-depth-d", "5.5"}}) {
    r = run(extra);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    sv::H5Reader h5(out);
    EXPECT_EQ(h5.attr_string("/patterns", "bed_weight"), "line");
    EXPECT_DOUBLE_EQ(h5.attr_double("/patterns", "cell_depth_d"), 5.5);
    EXPECT_EQ(h5.attr_string("/patterns", "cell_depth_source"), "camera sidecar");
  }
  r = run({"--cell-depth-d", "1"});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("--cell-depth-d 1 disagrees"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(sidecar + "' (camera sidecar), 5.5 d"), std::string::npos) << r.output;
  // A damaged depth line: refused, naming the sidecar and the value; no output left.
  std::filesystem::remove(out);
  {
    std::ifstream in(sidecar);
    std::stringstream text;
    text << in.rdbuf();
    std::string s = text.str();
    const auto at = s.find("cell_depth_d = ");
    ASSERT_NE(at, std::string::npos) << s;
    s.replace(at, s.find('\n', at) - at, "cell_depth_d = five");
    std::ofstream(sidecar) << s;
  }
  r = run({});
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find(sidecar), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("'five'"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(out));
  // No sidecar: the depth is unknown, so auto is coverage.
  std::filesystem::remove(sidecar);
  r = run({});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  sv::H5Reader h5(out);
  EXPECT_EQ(h5.attr_string("/patterns", "bed_weight"), "coverage");
  EXPECT_FALSE(h5.has_attr("/patterns", "cell_depth_d"));
  EXPECT_FALSE(h5.exists("/patterns/line_density_profile"));  // coverage: no depth-aware profiles
  EXPECT_FALSE(h5.exists("/patterns/phase_peak_line_density"));
}
