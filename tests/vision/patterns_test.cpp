// Pattern labels (libvision/src/patterns.cpp) on kinematic movies with known truth
// (PatternBed) and on manufactured roll velocity fields.
#include "shakelab/vision/patterns.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <random>

#include "shakelab/vision/binarize.hpp"
#include "shakelab/vision/error.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/vision/synthetic.hpp"
#include "shakelab/vision/pattern_bed.hpp"
#include "test_support.hpp"

namespace sv = shakelab::vision;
using sv::BedState;
using sv::PatternLabel;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kD = 5;          // particle diameter, px
constexpr int kColumnPx = 10;     // 2 d, as the CLI default
// 450 frames at 1000 fps, 27.3 Hz: 12.3 periods, just above the 10 required (kept
// at every test scale: fewer would be the too-few-periods case).
constexpr std::int64_t kFrames = 450;

sv::PatternBedOptions bed(std::vector<sv::BedPart> parts, int width = 320) {
  sv::PatternBedOptions o;
  o.width_px = width;
  o.diameter_px = kD;
  o.parts = std::move(parts);
  o.seed = shakelab::test::test_seed(11);
  return o;
}

sv::PatternAnalysisOptions analysis(const sv::PatternBedOptions& b) {
  sv::PatternAnalysisOptions a;
  a.symmetry.fps = b.fps;
  a.symmetry.shake_hz = b.shake_hz;
  a.symmetry.column_px = kColumnPx;
  a.patterns.diameter_px = b.diameter_px;
  return a;
}

struct Outcome {
  sv::PatternResult result;
  sv::SymmetryResult symmetry;
};

Outcome run(const sv::PatternBedOptions& b, sv::PatternAnalysisOptions a, const sv::MeanFlow& flow = {},
        std::int64_t frames = kFrames, bool base_known = true) {
  sv::PatternBed movie(b);
  sv::PatternAnalyzer an(a, b.width_px, b.height_px);
  sv::Image<std::uint8_t> img;
  sv::Image<std::uint16_t> f16(b.width_px, b.height_px);
  for (std::int64_t i = 0; i < frames; ++i) {
    movie.render(i, img);
    for (std::size_t k = 0; k < img.size(); ++k) f16.data()[k] = img.data()[k];
    an.add(f16.view(), 8, base_known ? movie.base_row(i / b.fps) : std::nan(""));
  }
  Outcome r;
  r.result = an.finish(flow, &r.symmetry);
  return r;
}

std::string dump(const Outcome& run) {
  const auto& r = run.result;
  std::string s = "summary: " + sv::summarize(r, kD) + "\n";
  for (const auto& w : r.reasons) s += "reason: " + w + "\n";
  for (const auto& c : r.columns) {
    char buf[240];
    std::snprintf(buf, sizeof buf,
                  "x %3d-%3d %-12s temporal %-12s peak %.2f at %.1f px inv %.2f float %.2f dense %.2f com_sd %.2f px amp %+.2f "
                  "conf %.2f %s\n",
                  c.begin_px, c.end_px, sv::to_string(c.label), sv::to_string(c.temporal), c.peak_fraction,
                  c.peak_height_px, c.inversion, c.floating, c.dense_frames, c.com_sd_px, c.wave_amplitude_px, c.confidence,
                  c.reason.c_str());
    s += buf;
  }
  return s;
}

PatternLabel expected(BedState s) {
  switch (s) {
    case BedState::kSolid: return PatternLabel::kSolid;
    case BedState::kBouncing: return PatternLabel::kBouncing;
    case BedState::kWave: return PatternLabel::kWave;
    case BedState::kFloating: return PatternLabel::kLeidenfrost;
    case BedState::kGas: return PatternLabel::kGas;
    case BedState::kCluster: return PatternLabel::kCluster;
    case BedState::kDoubled: return PatternLabel::kBouncing;  // period-2 without a node
  }
  return PatternLabel::kUndetermined;
}

// Every column has its part's label except within two columns of a part boundary
// (the requirement: a boundary column holds both states, and its
// neighbours' measures are smoothed over a diameter). Returns the count checked.
int expect_labels(const Outcome& run, const sv::PatternBedOptions& b, PatternLabel override_label = PatternLabel::kUndetermined) {
  if (std::getenv("SHAKELAB_VERBOSE")) std::printf("%s", dump(run).c_str());
  int checked = 0, right = 0;
  for (const auto& c : run.result.columns) {
    bool near = false;
    for (const auto& p : b.parts)
      for (int e : {p.begin_px, p.end_px})
        if (e > 0 && e < b.width_px && c.end_px > e - 2 * kColumnPx && c.begin_px < e + 2 * kColumnPx) near = true;
    BedState s = BedState::kSolid;
    bool inside = false;
    for (const auto& p : b.parts)
      if (0.5 * (c.begin_px + c.end_px) >= p.begin_px && 0.5 * (c.begin_px + c.end_px) < p.end_px) s = p.state, inside = true;
    if (near || !inside) continue;
    const PatternLabel want = override_label != PatternLabel::kUndetermined ? override_label : expected(s);
    ++checked;
    right += c.label == want;
    EXPECT_EQ(c.label, want) << "column x " << c.begin_px << "-" << c.end_px << " (" << sv::to_string(s) << ")\n"
                             << dump(run);
  }
  std::printf("labels right: %d of %d columns checked\n", right, checked);
  return checked;
}

TEST(Patterns, SolidBedIsSolid) {
  const auto b = bed({{BedState::kSolid, 0, 320}});
  const Outcome r = run(b, analysis(b));
  ASSERT_TRUE(r.result.determined) << dump(r);
  EXPECT_GT(expect_labels(r, b), 20);
  EXPECT_EQ(r.result.name, "solid") << dump(r);
}

TEST(Patterns, BouncingBedIsBB) {
  const auto b = bed({{BedState::kBouncing, 0, 320}});
  const Outcome r = run(b, analysis(b));
  EXPECT_GT(expect_labels(r, b), 20);
  EXPECT_EQ(r.result.name, "BB") << dump(r);
}

TEST(Patterns, StandingWaveWithThreeNodesIsUWWithThreeNodes) {
  const auto b = bed({{BedState::kWave, 0, 320}});
  const Outcome r = run(b, analysis(b));
  EXPECT_GT(expect_labels(r, b), 20);
  EXPECT_EQ(r.result.name, "UW") << dump(r);
  ASSERT_EQ(r.result.segments.size(), 1u) << dump(r);
  const auto& s = r.result.segments[0];
  EXPECT_EQ(s.nodes, 3) << dump(r);
  // Nodes at (2j + 1) W / 6; located by interpolation between column centres, so
  // within one column (10 px) of the truth.
  for (int j = 0; j < std::min(3, s.nodes); ++j) EXPECT_NEAR(s.node_x_px[j], (2 * j + 1) * 320.0 / 6, kColumnPx);
  EXPECT_NEAR(s.wavelength_px, 2 * 320.0 / 3, kColumnPx);
}

TEST(Patterns, DenseLayerFloatingOverGasIsLS) {
  const auto b = bed({{BedState::kFloating, 0, 320}});
  const Outcome r = run(b, analysis(b));
  EXPECT_GT(expect_labels(r, b), 20);
  EXPECT_EQ(r.result.name, "LS") << dump(r);
}

TEST(Patterns, GasIsGas) {
  const auto b = bed({{BedState::kGas, 0, 320}});
  const Outcome r = run(b, analysis(b));
  EXPECT_GT(expect_labels(r, b), 20);
  EXPECT_EQ(r.result.name, "gas") << dump(r);
}

TEST(Patterns, AperiodicDenseBlobIsCluster) {
  const auto b = bed({{BedState::kCluster, 0, 320}});
  const Outcome r = run(b, analysis(b));
  EXPECT_GT(expect_labels(r, b), 20);
  EXPECT_EQ(r.result.name, "cluster") << dump(r);
}

TEST(Patterns, BouncingBedBesideGasIsBBPlusGas) {
  const auto b = bed({{BedState::kGas, 0, 160}, {BedState::kBouncing, 160, 320}});
  const Outcome r = run(b, analysis(b));
  EXPECT_GT(expect_labels(r, b), 20);
  EXPECT_EQ(r.result.name, "BB+Gas") << dump(r);
}

TEST(Patterns, FloatingLayerBesideGasIsLSPlusGas) {
  const auto b = bed({{BedState::kFloating, 0, 160}, {BedState::kGas, 160, 320}});
  const Outcome r = run(b, analysis(b));
  EXPECT_GT(expect_labels(r, b), 20);
  EXPECT_EQ(r.result.name, "LS+Gas") << dump(r);
  const std::string s = sv::summarize(r.result, kD);
  EXPECT_NE(s.find("LS x = 0"), std::string::npos) << s;
}


// A flat period-doubled bed (every column flies high and low in alternate periods,
// in phase: F = 5, Gamma = 9 in docs/fidelity.md) is period-2 but has no node: not
// the study's standing wave. Before the node rule `patterns` called it UW.
TEST(Patterns, FlatPeriodDoubledBedIsBBNotUW) {
  const auto b = bed({{BedState::kDoubled, 0, 320}});
  const Outcome r = run(b, analysis(b));
  ASSERT_TRUE(r.result.determined) << dump(r);
  // The premise: the temporal class is period-2 in (nearly) every column, so the
  // node rule, not the temporal class, is what decides.
  int p2 = 0;
  for (const auto& c : r.result.columns) p2 += c.temporal == sv::TemporalClass::kPeriod2;
  EXPECT_GE(p2, static_cast<int>(r.result.columns.size()) - 2) << dump(r);
  EXPECT_GT(expect_labels(r, b), 20);
  EXPECT_EQ(r.result.name, "BB") << dump(r);
  ASSERT_EQ(r.result.segments.size(), 1u) << dump(r);
  EXPECT_TRUE(r.result.segments[0].period_doubled);
  EXPECT_EQ(r.result.segments[0].nodes, 0);
  // Its f/2 amplitude has one sign in every inner column (flat), as the rule assumes.
  int pos = 0, neg = 0;
  for (std::size_t c = 1; c + 1 < r.result.columns.size(); ++c)
    (r.result.columns[c].wave_amplitude_px > 0 ? pos : neg) += 1;
  EXPECT_EQ(std::min(pos, neg), 0) << dump(r);
  EXPECT_NE(sv::summarize(r.result, kD).find("period-2 without a node"), std::string::npos) << dump(r);
  // A period-1 BB is not marked period-doubled.
  const auto b1 = bed({{BedState::kBouncing, 0, 320}});
  const Outcome r1 = run(b1, analysis(b1));
  ASSERT_FALSE(r1.result.segments.empty());
  EXPECT_FALSE(r1.result.segments[0].period_doubled) << dump(r1);
}

// The same beside a gas: BB+Gas, the wave's name nowhere; and a standing wave of
// one node (the simulated wave's count) beside a gas stays UW+Gas.
TEST(Patterns, FlatPeriodDoubledBedBesideGasIsBBPlusGasAndOneNodeWaveStaysUW) {
  const auto b = bed({{BedState::kGas, 0, 160}, {BedState::kDoubled, 160, 320}});
  const Outcome r = run(b, analysis(b));
  EXPECT_GT(expect_labels(r, b), 20);
  EXPECT_EQ(r.result.name, "BB+Gas") << dump(r);
  auto w = bed({{BedState::kGas, 0, 160}, {BedState::kWave, 160, 320}});
  w.wave_nodes = 1;
  const Outcome rw = run(w, analysis(w));
  EXPECT_GT(expect_labels(rw, w), 20);
  EXPECT_EQ(rw.result.name, "UW+Gas") << dump(rw);
  for (const auto& s : rw.result.segments)
    if (s.label == PatternLabel::kWave) {
      EXPECT_EQ(s.nodes, 1) << dump(rw);
      ASSERT_FALSE(s.node_x_px.empty());
      EXPECT_NEAR(s.node_x_px[0], 240, kColumnPx);  // cos(pi (x - 160) / 160): node at the middle
    }
}

// The node rule on the kernel's own inputs: 30 columns of 10 px, all dense and
// period-2 but the middle three, which are period-1 (a standing wave's node columns
// have little f/2 motion). Each period-2 segment alone holds no sign change; the
// f/2 amplitude cos(pi x / 300) changes sign across the period-1 run, so both are
// one wave (UW), while the same classes with a uniform f/2 amplitude are a flat
// period-doubled bed (BB).
sv::PatternResult label_split_bed(bool standing) {
  constexpr int kCols = 30, kW = 10;
  constexpr double kFps = 1000, kHz = 27.3;
  constexpr std::int64_t kN = 400;  // 10.9 drive periods: above min_periods 10
  sv::SymmetryResult sym;
  sym.fps = kFps;
  sym.shake_hz = kHz;
  sym.frames = kN;
  sym.periods = kN * kHz / kFps;
  sym.frames_per_period = kFps / kHz;
  sym.determined = true;
  sym.container_frame = true;
  sv::ColumnSignals sig;
  sig.columns = kCols;
  sig.frames = kN;
  sig.bed_com_px.resize(static_cast<std::size_t>(kN) * kCols);
  sig.surface_px = sig.bed_com_px;
  sv::ColumnProfiles prof;
  prof.columns = kCols;
  prof.bins = 20;
  prof.bin_px = 2.5;
  for (int c = 0; c < kCols; ++c) {
    sv::ColumnMeasures m;
    m.begin_px = c * kW;
    m.end_px = (c + 1) * kW;
    m.cls = m.raw_cls = (c >= 14 && c <= 16) ? sv::TemporalClass::kPeriod1 : sv::TemporalClass::kPeriod2;
    m.confidence = 1;
    sym.columns.push_back(m);
    prof.edges.emplace_back(m.begin_px, m.end_px);
    // Dense from the base to 3 d (0.9), empty above: not floating, not inverted.
    for (int b = 0; b < prof.bins; ++b) prof.fraction.push_back(b < 6 ? 0.9 : 0.0);
    prof.floating.push_back(0);
    prof.dense_frames.push_back(1);
    prof.com_mean_px.push_back(7);
    prof.com_sd_px.push_back(3);  // moves relative to the base: BB, not solid (0.5 px)
    const double x = (c + 0.5) * kW;
    const double amp = standing ? 4 * std::cos(kPi * x / 300) : 4.0;
    for (std::int64_t t = 0; t < kN; ++t)
      sig.bed_com_px[static_cast<std::size_t>(t) * kCols + c] = static_cast<float>(
          7 + amp * std::cos(kPi * kHz * t / kFps) + 2 * std::sin(2 * kPi * kHz * t / kFps));
  }
  prof.frames = prof.frames_with_base = kN;
  sv::PatternOptions o;
  o.diameter_px = kD;
  return sv::label_patterns(sym, sig, prof, {}, o, kHz);
}

TEST(Patterns, WaveSplitByPeriodOneNodeColumnsStaysUWFlatBedIsBB) {
  const sv::PatternResult wave = label_split_bed(true);
  ASSERT_TRUE(wave.determined);
  EXPECT_EQ(wave.name, "UW+BB") << sv::summarize(wave, kD);
  for (int c = 0; c < 30; ++c)
    EXPECT_EQ(wave.columns[c].label, (c >= 14 && c <= 16) ? PatternLabel::kBouncing : PatternLabel::kWave)
        << "column " << c << ": " << sv::summarize(wave, kD);
  const sv::PatternResult flat = label_split_bed(false);
  EXPECT_EQ(flat.name, "BB") << sv::summarize(flat, kD);
  for (const auto& c : flat.columns) EXPECT_EQ(c.label, PatternLabel::kBouncing) << sv::summarize(flat, kD);
  ASSERT_EQ(flat.segments.size(), 1u) << sv::summarize(flat, kD);
  EXPECT_TRUE(flat.segments[0].period_doubled);  // 27 of 30 columns period-2
}
// The bundled synthetic bed (SyntheticBed: period-2 wave on the right half beside a
// gas, the docs' example): UW+Gas, and the wave's nodes.
TEST(Patterns, SyntheticBedIsUWPlusGasWithItsNodes) {
  sv::SyntheticBedOptions b;  // 512 x 256, d = 5 px, A = 15 px, wavelength 20 d
  sv::SyntheticBed movie(b);
  sv::PatternAnalysisOptions a;
  a.symmetry.fps = b.fps;
  a.symmetry.shake_hz = b.shake_hz;
  a.symmetry.column_px = kColumnPx;
  a.patterns.diameter_px = b.diameter_px;
  sv::PatternAnalyzer an(a, b.width_px, b.height_px);
  sv::Image<std::uint8_t> img;
  sv::Image<std::uint16_t> f16(b.width_px, b.height_px);
  for (std::int64_t i = 0; i < kFrames; ++i) {
    movie.render(i, img);
    for (std::size_t k = 0; k < img.size(); ++k) f16.data()[k] = img.data()[k];
    an.add(f16.view(), 8, movie.base_row(i / b.fps));
  }
  Outcome r;
  r.result = an.finish({}, &r.symmetry);
  sv::PatternBedOptions truth;
  truth.width_px = b.width_px;
  truth.parts = {{BedState::kGas, 0, 256}, {BedState::kWave, 256, 512}};
  EXPECT_GT(expect_labels(r, truth), 40);
  EXPECT_EQ(r.result.name, "UW+Gas") << dump(r);
  // Nodes of cos(k (x - 256)) with a 100 px wavelength: 256 + 25, 75, ..., 225 px.
  for (const auto& s : r.result.segments)
    if (s.label == PatternLabel::kWave && s.last_column - s.first_column > 10) {
      EXPECT_EQ(s.nodes, 5) << dump(r);
      for (std::size_t j = 0; j < s.node_x_px.size() && j < 5; ++j)
        EXPECT_NEAR(s.node_x_px[j], 281 + 50.0 * j, kColumnPx) << "node " << j;
      EXPECT_NEAR(s.wavelength_px, 100, kColumnPx);
    }
}

// The command on a synth-bed movie with the base motion given: summary, HDF5 and
// picture; bad options fail naming the option and leave no output.
TEST(PatternsCli, SyntheticBedMovieGivesUWPlusGas) {
  using shakelab::test::run_cli;
  const auto dir = shakelab::test::scratch_dir();
  const std::string movie = (dir / "bed.h5").string(), out = (dir / "pat.h5").string();
  ASSERT_EQ(run_cli({"synth-bed", "-o", movie, "--frames", "450", "--width", "256", "--height", "256", "--gas", "60",
                     "-q"}).exit_code, 0);
  const auto r = run_cli({"patterns", movie, "-o", out, "--shake-hz", "27.3", "--particle-diameter-px", "5",
                          "--base-row", "230", "--base-amplitude-px", "15", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("UW+Gas: "), std::string::npos) << r.output;
  ASSERT_TRUE(std::filesystem::exists(dir / "pat.png"));
  sv::H5Reader h5(out);
  const auto lab = h5.read<std::int8_t>("/patterns/label");
  ASSERT_EQ(lab.size(), 26u);  // 256 px / 10 px: 25 columns + a 6 px one
  EXPECT_EQ(lab[2], static_cast<std::int8_t>(PatternLabel::kGas));
  EXPECT_EQ(lab[20], static_cast<std::int8_t>(PatternLabel::kWave));
  EXPECT_EQ(h5.read_string("/patterns/name"), "UW+Gas");
  // Without the base: undetermined, with the reason, still exit 0 (a result).
  const auto nb = run_cli({"patterns", movie, "-o", out, "--shake-hz", "27.3", "--particle-diameter-px", "5", "--no-pictures", "-q"});
  EXPECT_EQ(nb.exit_code, 0) << nb.output;
  EXPECT_NE(nb.output.find("undetermined: no base in view"), std::string::npos) << nb.output;
  // Bad option: one line naming it, no output file.
  const std::string bad = (dir / "bad.h5").string();
  const auto e = run_cli({"patterns", movie, "-o", bad, "--shake-hz", "27.3", "--particle-diameter-px", "5", "--dense-fraction", "2", "-q"});
  EXPECT_NE(e.exit_code, 0);
  EXPECT_NE(e.output.find("--dense-fraction"), std::string::npos) << e.output;
  EXPECT_FALSE(std::filesystem::exists(bad));
  EXPECT_FALSE(std::filesystem::exists(sv::partial_path(bad)));
}

// --follow-base: the base plate found in every frame of the movie (the detector of
// `shakelab base`) puts symmetry and patterns in the container's frame without a
// hand-given base row; the same wave beside the same gas comes out.
TEST(PatternsCli, FollowBaseFindsTheBaseOfAMovie) {
  using shakelab::test::run_cli;
  const auto dir = shakelab::test::scratch_dir();
  const std::string movie = (dir / "bed.h5").string();
  ASSERT_EQ(run_cli({"synth-bed", "-o", movie, "--frames", "450", "--width", "256", "--height", "256", "--gas", "60",
                     "-q"}).exit_code, 0);
  const std::string pat = (dir / "pat.h5").string(), sym = (dir / "sym.h5").string();
  const auto p = run_cli({"patterns", movie, "-o", pat, "--shake-hz", "27.3", "--particle-diameter-px", "5",
                          "--follow-base", "--no-pictures", "-q"});
  ASSERT_EQ(p.exit_code, 0) << p.output;
  EXPECT_NE(p.output.find("UW+Gas: "), std::string::npos) << p.output;
  const auto s = run_cli({"symmetry", movie, "--shake-hz", "27.3", "--particle-diameter-px", "5", "--column-d", "2",
                          "--follow-base", "-o", sym, "--no-pictures", "-q"});
  ASSERT_EQ(s.exit_code, 0) << s.output;
  EXPECT_NE(s.output.find("period-2 wave for x in"), std::string::npos) << s.output;
  EXPECT_NE(s.output.find("asynchronous gas for x in 0"), std::string::npos) << s.output;
  sv::H5Reader h5(sym);
  EXPECT_EQ(h5.attr_string("/symmetry", "deciding_signal"), "bed_com_height_px");  // container frame
  // A hand-given base row and --follow-base together: refused, naming the flag.
  const std::string bad = (dir / "bad.h5").string();
  const auto e = run_cli({"patterns", movie, "-o", bad, "--shake-hz", "27.3", "--particle-diameter-px", "5",
                          "--follow-base", "--base-row", "230", "-q"});
  EXPECT_NE(e.exit_code, 0);
  EXPECT_NE(e.output.find("--follow-base"), std::string::npos) << e.output;
  EXPECT_FALSE(std::filesystem::exists(bad));
}

// --follow-base without --shake-hz: the drive frequency is the base plate's own
// measured motion (issue 13), not the estimate from the bed's signals. synth-bed
// drives its plate at 27.3 Hz; the base tests bound the fit's f to 0.1 %, so the
// same bound holds here, and the wave and the gas come out as with f given.
TEST(PatternsCli, FollowBaseMeasuresTheDriveForSymmetry) {
  using shakelab::test::run_cli;
  const auto dir = shakelab::test::scratch_dir();
  const std::string movie = (dir / "bed.h5").string(), sym = (dir / "sym.h5").string();
  ASSERT_EQ(run_cli({"synth-bed", "-o", movie, "--frames", "450", "--width", "256", "--height", "256", "--gas", "60",
                     "-q"}).exit_code, 0);
  const auto s = run_cli({"symmetry", movie, "--particle-diameter-px", "5", "--column-d", "2", "--follow-base", "-o",
                          sym, "--no-pictures"});
  ASSERT_EQ(s.exit_code, 0) << s.output;
  EXPECT_NE(s.output.find("measured from the base plate"), std::string::npos) << s.output;
  EXPECT_NE(s.output.find("period-2 wave for x in"), std::string::npos) << s.output;
  sv::H5Reader h5(sym);
  EXPECT_EQ(h5.attr_string("/symmetry", "shake_hz_source"), "base");
  EXPECT_NEAR(h5.attr_double("/symmetry", "shake_hz"), 27.3, 27.3e-3);
}

// A velocity field from a PIV file (here piv-synth's 2-roll truth field): the
// rolls are counted over the dense wave's columns, the gas stays a gas.
TEST(PatternsCli, PivRollsOverTheWaveAreConvection) {
  using shakelab::test::run_cli;
  const auto dir = shakelab::test::scratch_dir();
  const std::string movie = (dir / "bed.h5").string(), out = (dir / "pat.h5").string();
  ASSERT_EQ(run_cli({"synth-bed", "-o", movie, "--frames", "450", "--width", "256", "--height", "256", "--gas", "60",
                     "-q"}).exit_code, 0);
  const auto p = run_cli({"piv-synth", "-o", (dir / "rolls").string(), "--flow", "rolls", "--rolls", "2", "--width",
                          "256", "--height", "256", "--truth-step-px", "8"});
  ASSERT_EQ(p.exit_code, 0) << p.output;
  const auto r = run_cli({"patterns", movie, "-o", out, "--shake-hz", "27.3", "--particle-diameter-px", "5",
                          "--base-row", "230", "--base-amplitude-px", "15", "--piv",
                          (dir / "rolls_truth.h5").string(), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("convection (2 rolls): "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("gas x = 0"), std::string::npos) << r.output;
  sv::H5Reader h5(out);
  const auto sense = h5.read<std::int8_t>("/patterns/rolls/sense");
  ASSERT_EQ(sense.size(), 2u);
  EXPECT_EQ(sense[0], -sense[1]);  // counter-rotating
}

// Stream function psi = U L/(n pi) sin(n pi (x - x0) / L) sin(pi z / H): n rolls of
// alternating sense side by side, divergence-free; velocity (dpsi/dz, -dpsi/dx).
sv::MeanFlow rolls(int n, double x0, double L, double H, double u_px_s, int nx = 40, int nz = 10, double noise = 0,
                   std::uint64_t seed = 1) {
  sv::MeanFlow f;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, noise);
  for (int ix = 0; ix < nx; ++ix) f.x_px.push_back(x0 + (ix + 0.5) * L / nx);
  for (int iz = 0; iz < nz; ++iz) f.z_px.push_back((iz + 0.5) * H / nz);
  const double kx = n * kPi / L, kz = kPi / H, a = u_px_s / kz;
  for (int iz = 0; iz < nz; ++iz)
    for (int ix = 0; ix < nx; ++ix) {
      const double x = f.x_px[ix] - x0, z = f.z_px[iz];
      f.vx.push_back(static_cast<float>(a * kz * std::sin(kx * x) * std::cos(kz * z) + (noise > 0 ? g(rng) : 0)));
      f.vz.push_back(static_cast<float>(-a * kx * std::cos(kx * x) * std::sin(kz * z) + (noise > 0 ? g(rng) : 0)));
      f.valid.push_back(1);
    }
  return f;
}

sv::PatternOptions roll_options() {
  sv::PatternOptions o;
  o.diameter_px = kD;
  return o;
}

TEST(PatternRolls, TwoAndFourRollsAreCountedExactlyWithCentresAndSense) {
  for (int n : {2, 4}) {
    // 1 d per period (136 px/s at 27.3 Hz): a typical convection speed of the study.
    const auto f = rolls(n, 0, 320, 60, kD * 27.3);
    const sv::RollResult r = sv::find_rolls(f, roll_options(), 27.3);
    ASSERT_TRUE(r.determined) << r.reason;
    ASSERT_EQ(r.rolls.size(), static_cast<std::size_t>(n));
    for (int j = 0; j < n; ++j) {
      // Centre at (j + 1/2) L / n, within one grid cell (8 px); senses alternate.
      EXPECT_NEAR(r.rolls[j].x_px, (j + 0.5) * 320.0 / n, 8.0) << "roll " << j << " of " << n;
      EXPECT_NEAR(r.rolls[j].z_px, 30, 6.0);
      EXPECT_NEAR(r.rolls[j].begin_px, j * 320.0 / n, 8.0);
      if (j) {
        EXPECT_NE(r.rolls[j].counter_clockwise(), r.rolls[j - 1].counter_clockwise());
      }
    }
    // psi ~ sin(kx x) sin(kz z) with a > 0: omega = -lap psi > 0 where psi > 0 (the first roll).
    EXPECT_TRUE(r.rolls[0].counter_clockwise());
    EXPECT_LT(r.divergence_ratio, 0.1);
  }
}

TEST(PatternRolls, NoisyRollsStillCountedPureNoiseIsUndeterminedStillFieldHasNoRolls) {
  const double u = kD * 27.3;
  // Noise of 20 % of the roll speed per vector (the time mean of a few hundred PIV
  // pairs is quieter than that): still 2 rolls.
  const auto noisy = rolls(2, 0, 320, 60, u, 40, 10, 0.2 * u, 3);
  const auto r1 = sv::find_rolls(noisy, roll_options(), 27.3);
  ASSERT_TRUE(r1.determined) << r1.reason;
  EXPECT_EQ(r1.rolls.size(), 2u);
  std::printf("divergence ratio: 20 %% noise %.3f\n", r1.divergence_ratio);
  // Noise alone, as fast as the rolls: divergence as large as the vorticity.
  auto pure = rolls(2, 0, 320, 60, 0, 40, 10, u, 4);
  const auto r2 = sv::find_rolls(pure, roll_options(), 27.3);
  EXPECT_FALSE(r2.determined);
  EXPECT_NE(r2.reason.find("too noisy"), std::string::npos) << r2.reason;
  EXPECT_GT(r2.divergence_ratio, 0.5);
  std::printf("divergence ratio: pure noise %.3f\n", r2.divergence_ratio);
  // A still bed: below the speed threshold, determined with no rolls.
  auto still = rolls(2, 0, 320, 60, 0, 40, 10, 0.01 * u, 5);
  const auto r3 = sv::find_rolls(still, roll_options(), 27.3);
  EXPECT_TRUE(r3.determined) << r3.reason;
  EXPECT_TRUE(r3.rolls.empty());
}

TEST(Patterns, RollsOverADenseBedAreConvection) {
  const auto b = bed({{BedState::kSolid, 0, 320}});
  const Outcome r = run(b, analysis(b), rolls(4, 0, 320, 60, kD * 27.3));
  expect_labels(r, b, PatternLabel::kConvection);
  EXPECT_EQ(r.result.name, "convection (4 rolls)") << dump(r);
}

TEST(Patterns, TwoRollsBesideAFloatingLayerArePartialConvection) {
  const auto b = bed({{BedState::kFloating, 0, 160}, {BedState::kSolid, 160, 320}});
  // Rolls only over the right half; the left half of the field is at rest.
  auto f = rolls(2, 160, 160, 60, kD * 27.3, 20, 10);
  const Outcome r = run(b, analysis(b), f);
  if (std::getenv("SHAKELAB_VERBOSE")) std::printf("%s", dump(r).c_str());
  EXPECT_EQ(r.result.name, "partial convection (2 rolls + LS)") << dump(r);
  for (const auto& c : r.result.columns) {
    if (c.end_px <= 160 - 2 * kColumnPx) {
      EXPECT_EQ(c.label, PatternLabel::kLeidenfrost) << dump(r);
    }
    if (c.begin_px >= 160 + 2 * kColumnPx) {
      EXPECT_EQ(c.label, PatternLabel::kConvection) << dump(r);
    }
  }
}

// Four rolls turning the whole floating layer over: its columns are LS by their
// profile, but the study's convection rolls turn the density-inverted bed over, so a
// floating column the mean flow moves (at least roll_fraction x the fastest column's
// speed: jets and centres alike) is convection, and the run is `convection (4 rolls)`,
// not `LS`. (TwoRollsBesideAFloatingLayerArePartialConvection: where the field is
// still, the layer stays LS.)
TEST(Patterns, RollsTurningAFloatingLayerOverAreConvection) {
  const auto b = bed({{BedState::kFloating, 0, 320}});
  const Outcome r = run(b, analysis(b), rolls(4, 0, 320, 60, kD * 27.3));
  EXPECT_EQ(r.result.name, "convection (4 rolls)") << dump(r);
  ASSERT_EQ(r.result.rolls.rolls.size(), 4u);
  ASSERT_EQ(r.result.rolls.column_speed_px_s.size(), 40u);  // the field's grid columns
  int convecting = 0;
  for (const auto& c : r.result.columns) convecting += c.label == PatternLabel::kConvection;
  EXPECT_EQ(convecting, static_cast<int>(r.result.columns.size())) << dump(r);
}

// Failure modes: every column undetermined with the reason.
void expect_undetermined(const Outcome& r, const std::string& why) {
  EXPECT_FALSE(r.result.determined) << dump(r);
  EXPECT_EQ(r.result.name, "undetermined");
  ASSERT_FALSE(r.result.reasons.empty());
  bool found = false;
  for (const auto& s : r.result.reasons) found |= s.find(why) != std::string::npos;
  EXPECT_TRUE(found) << why << "\n" << dump(r);
  for (const auto& c : r.result.columns) {
    EXPECT_EQ(c.label, PatternLabel::kUndetermined);
    EXPECT_FALSE(c.reason.empty());
  }
  EXPECT_NE(sv::summarize(r.result, kD).find("undetermined: "), std::string::npos);
}

TEST(PatternsFailure, TooFewPeriods) {
  const auto b = bed({{BedState::kBouncing, 0, 160}});
  expect_undetermined(run(b, analysis(b), {}, 150), "too few periods");  // 4.1 periods
}

TEST(PatternsFailure, TooFewFramesPerPeriod) {
  auto b = bed({{BedState::kBouncing, 0, 160}});
  b.fps = 100;  // 3.66 frames per period
  expect_undetermined(run(b, analysis(b), {}, 450), "too few frames per period");
}

TEST(PatternsFailure, NoBaseInView) {
  const auto b = bed({{BedState::kBouncing, 0, 160}});
  // Unknown base row, and separately the analysed rows cut above the base.
  expect_undetermined(run(b, analysis(b), {}, kFrames, false), "no base in view");
  auto a = analysis(b);
  a.symmetry.region = {0, 110};  // the base moves between rows 130 and 150
  expect_undetermined(run(b, a), "no base in view");
}

TEST(PatternsFailure, NoisyVelocityFieldLeavesLabelsButNotRolls) {
  const auto b = bed({{BedState::kSolid, 0, 320}});
  const Outcome r = run(b, analysis(b), rolls(2, 0, 320, 60, 0, 40, 10, kD * 27.3, 9));
  EXPECT_FALSE(r.result.rolls.determined);
  bool found = false;
  for (const auto& s : r.result.reasons) found |= s.find("too noisy to count rolls") != std::string::npos;
  EXPECT_TRUE(found) << dump(r);
  expect_labels(r, b);  // still solid: noise does not make convection
  EXPECT_EQ(r.result.name, "solid");
}

// The inline threshold (grey levels, solid when v > level) gives the same profiles as
// binarized frames.
TEST(PatternsProfiles, InlineThresholdEqualsBinaryFrames) {
  auto b = bed({{BedState::kGas, 0, 160}, {BedState::kBouncing, 160, 320}});
  sv::PatternBed movie(b);
  sv::ProfileAccumulatorOptions po;
  po.column_px = kColumnPx;
  po.diameter_px = kD;
  sv::ColumnProfileAccumulator a(po, b.width_px, b.height_px), c(po, b.width_px, b.height_px);
  sv::Image<std::uint8_t> img, bin;
  sv::Image<std::uint16_t> f16(b.width_px, b.height_px);
  for (int i = 0; i < 60; ++i) {
    movie.render(i, img);
    for (std::size_t k = 0; k < img.size(); ++k) f16.data()[k] = img.data()[k];
    double level = 0;
    sv::binarize(f16.view(), 8, {}, bin, &level);
    a.add(bin.view(), movie.base_row(i / b.fps));
    c.add(f16.view(), -1, level, movie.base_row(i / b.fps));
  }
  const auto ra = a.result(), rc = c.result();
  ASSERT_EQ(ra.fraction.size(), rc.fraction.size());
  for (std::size_t k = 0; k < ra.fraction.size(); ++k) ASSERT_EQ(ra.fraction[k], rc.fraction[k]) << k;
  EXPECT_EQ(ra.floating, rc.floating);
  EXPECT_EQ(ra.com_sd_px, rc.com_sd_px);
  EXPECT_EQ(ra.frames_with_base, 60);
}

// The picture of a deep cell: spheres placed at random through a cell D deep project
// to a Boolean model of disks, n = phi D / (pi d^3 / 6) centres per unit area, covering
// c = 1 - exp(-1.5 phi D / d) of a row (docs/fidelity.md 12.1). Each frame draws new
// centres: a dilute gas (phi_gas) from the base up to split_d, a denser slab (phi_top)
// from split_d to top_d; the base is still, at the bottom.
struct DeepCellFrames {
  double phi_gas = 0, phi_top = 0, split_d = 0, top_d = 0;
};
constexpr double kDeepD = 10;     // px per diameter: disks smooth enough for coverage
constexpr double kDeepDepthD = 5.5;  // the study's cell depth

// Draws the Boolean model's disks for a slab of volume fraction phi from z0_d to z1_d
// above base_row (new centres on every call, over the frame's width plus a radius
// either side: no thin edges).
void draw_deep_slab(sv::Image<std::uint16_t>& f, std::mt19937_64& rng, double base_row, double phi, double z0_d,
                    double z1_d) {
  std::uniform_real_distribution<double> u(0, 1);
  const int w = f.width();
  const double per_px2 = 6 / kPi * kDeepDepthD / (kDeepD * kDeepD);  // centres per px^2 per unit phi
  const double r2 = 0.25 * kDeepD * kDeepD;
  const double x0 = -0.5 * kDeepD, x1 = w + 0.5 * kDeepD, z0 = z0_d * kDeepD, z1 = z1_d * kDeepD;
  std::poisson_distribution<int> count(phi * per_px2 * (x1 - x0) * (z1 - z0));
  for (int k = count(rng); k > 0; --k) {
    const double cx = x0 + (x1 - x0) * u(rng), cy = base_row - (z0 + (z1 - z0) * u(rng));
    for (int y = std::max(0, static_cast<int>(cy - kDeepD)); y < std::min(static_cast<int>(base_row),
                                                                          static_cast<int>(cy + kDeepD)); ++y)
      for (int x = std::max(0, static_cast<int>(cx - kDeepD)); x < std::min(w, static_cast<int>(cx + kDeepD)); ++x)
        if ((x + 0.5 - cx) * (x + 0.5 - cx) + (y + 0.5 - cy) * (y + 0.5 - cy) <= r2)
          f.data()[static_cast<std::size_t>(y) * w + x] = 255;
  }
}

// A blank deep-cell frame: the base (solid) below base_row.
void clear_deep_frame(sv::Image<std::uint16_t>& f, double base_row) {
  std::fill(f.data(), f.data() + f.size(), std::uint16_t{0});
  for (int y = static_cast<int>(base_row); y < f.height(); ++y)
    for (int x = 0; x < f.width(); ++x) f.data()[static_cast<std::size_t>(y) * f.width() + x] = 255;
}

Outcome run_deep_cell(const DeepCellFrames& cell, bool line_density) {
  const int w = 200, h = 300;           // 20 d x 30 d
  const double base_row = h - 10.0;     // the base's top surface
  sv::PatternAnalysisOptions a;
  a.symmetry.fps = 1000;
  a.symmetry.shake_hz = 50;             // 20 frames per period
  a.symmetry.column_px = 20;            // 2 d columns, as the CLI's default
  a.symmetry.bed_line_density = line_density;
  a.patterns.diameter_px = kDeepD;
  sv::PatternAnalyzer an(a, w, h);
  std::mt19937_64 rng(shakelab::test::test_seed(31));
  sv::Image<std::uint16_t> f(w, h);
  for (int i = 0; i < 240; ++i) {  // 12 periods
    clear_deep_frame(f, base_row);
    draw_deep_slab(f, rng, base_row, cell.phi_gas, 0, cell.split_d);
    draw_deep_slab(f, rng, base_row, cell.phi_top, cell.split_d, cell.top_d);
    an.add(f.view(), 8, base_row);
  }
  Outcome r;
  r.result = an.finish({}, &r.symmetry);
  return r;
}

double mean_of(const sv::PatternResult& r, double sv::ColumnPattern::*m) {
  double s = 0;
  for (const auto& c : r.columns) s += c.*m;
  return r.columns.empty() ? 0 : s / static_cast<double>(r.columns.size());
}

// A Leidenfrost layer (phi 0.33, 8-14 d) over a gas of phi 0.06, seen through 5.5 d:
// by coverage the gas covers 1 - exp(-0.495) = 0.39 and the layer 0.93, an inversion
// of 0.58, below the LS rule's 0.7; the line density -ln(1 - c) gives the volume
// fractions' 1 - 0.06 / 0.33 = 0.82 (plus the per-frame estimate's upward bias in the
// layer's fluctuating bins, hence up to 0.9) and an LS.
TEST(PatternsProfiles, DeepCellLayerOverGasIsLSByLineDensityNotByCoverage) {
  const DeepCellFrames ls{0.06, 0.33, 8, 14};
  const Outcome by_cover = run_deep_cell(ls, false), by_line = run_deep_cell(ls, true);
  if (std::getenv("SHAKELAB_VERBOSE")) std::printf("%s%s", dump(by_cover).c_str(), dump(by_line).c_str());
  const double inv_cover = mean_of(by_cover.result, &sv::ColumnPattern::inversion);
  const double inv_line = mean_of(by_line.result, &sv::ColumnPattern::inversion);
  std::printf("inversion: coverage %.3f (Boolean model 0.58), line density %.3f (volume fractions 0.82); "
              "floating %.2f / %.2f\n", inv_cover, inv_line,
              mean_of(by_cover.result, &sv::ColumnPattern::floating), mean_of(by_line.result, &sv::ColumnPattern::floating));
  EXPECT_NEAR(inv_cover, 0.58, 0.06);
  EXPECT_GE(inv_line, 0.76);
  EXPECT_LE(inv_line, 0.90);
  EXPECT_GE(mean_of(by_line.result, &sv::ColumnPattern::floating), 0.9);
  for (const auto& c : by_line.result.columns) EXPECT_EQ(c.label, PatternLabel::kLeidenfrost) << dump(by_line);
  for (const auto& c : by_cover.result.columns) EXPECT_NE(c.label, PatternLabel::kLeidenfrost) << dump(by_cover);
  EXPECT_EQ(by_line.result.name, "LS") << dump(by_line);
}

// The same two densities the other way up (a dense bed on the base, a gas above it):
// no inversion by either weight, and never an LS. Its layer floats in a few frames
// only (measured 0.13 by line density: where the first diameter, half empty at the
// base as under resting spheres, falls below half the frame's densest window), far
// below the LS rule's 0.75.
TEST(PatternsProfiles, DeepCellBedUnderGasIsNotLSByEitherWeight) {
  const DeepCellFrames bed_under_gas{0.33, 0.06, 6, 14};
  for (bool line : {false, true}) {
    const Outcome r = run_deep_cell(bed_under_gas, line);
    EXPECT_LT(mean_of(r.result, &sv::ColumnPattern::inversion), 0.3) << (line ? "line" : "coverage") << "\n" << dump(r);
    EXPECT_LT(mean_of(r.result, &sv::ColumnPattern::floating), 0.25) << (line ? "line" : "coverage") << "\n" << dump(r);
    for (const auto& c : r.result.columns) EXPECT_NE(c.label, PatternLabel::kLeidenfrost) << dump(r);
  }
}

// The phase-resolved peak line density keeps a flying bed's density. A slab of phi 0.33,
// 4 d thick, leaves the base and lands once per period (its bottom at 8 d x 4 s (1 - s)
// at phase s: up to 8 d): at each of the 16 phases over two periods it is a slab of
// line density 1.5 phi D / d = 2.72 (0.9-1.15 of it: the edges of a slab that moves
// 1.6 d per phase bin at take-off; measured 1.03-1.09), while the time-mean coverage
// profile, smeared over the flight, gives the line density of a dilute layer (below
// half of it). A gas of phi 0.05 spread over 0-12 d stays near its own 0.41: the phase
// bins' means of 30 frames scatter by about 10 % per 1 d window, and the maximum over
// about 12 independent windows lies some 2 s.d. up (measured 1.26-1.32; bound at
// 4.5 s.d.).
TEST(PatternsProfiles, PhasePeakLineDensityKeepsAFlyingBedDenseAndAGasDilute) {
  const int w = 200, h = 300;
  const double base_row = h - 10.0;
  const double fpp = 20;  // frames per period
  sv::ProfileAccumulatorOptions po;
  po.column_px = 20;
  po.diameter_px = kDeepD;
  po.line_density = true;
  po.frames_per_period = fpp;
  sv::ColumnProfileAccumulator bed(po, w, h), gas(po, w, h);
  std::mt19937_64 rng(shakelab::test::test_seed(37));
  sv::Image<std::uint16_t> f(w, h);
  for (int i = 0; i < 480; ++i) {  // 24 periods
    const double s = std::fmod(i / fpp, 1.0), z0 = 8 * 4 * s * (1 - s);
    clear_deep_frame(f, base_row);
    draw_deep_slab(f, rng, base_row, 0.33, z0, z0 + 4);
    bed.add(f.view(), -1, 127, base_row);  // solid: 255
    clear_deep_frame(f, base_row);
    draw_deep_slab(f, rng, base_row, 0.05, 0, 12);
    gas.add(f.view(), -1, 127, base_row);
  }
  const double slab = 1.5 * 0.33 * kDeepDepthD, dilute = 1.5 * 0.05 * kDeepDepthD;
  const sv::ColumnProfiles rb = bed.result(), rg = gas.result();
  ASSERT_EQ(rb.phase_peak_line_density.size(), static_cast<std::size_t>(rb.columns));
  for (int c = 0; c < rb.columns; ++c) {
    double peak_cover = 0;
    for (int b = 0; b < rb.bins; ++b)
      peak_cover = std::max(peak_cover, rb.fraction[static_cast<std::size_t>(c) * rb.bins + b]);
    const double time_mean_peak = -std::log1p(-peak_cover);
    const double pb = rb.phase_peak_line_density[c], pg = rg.phase_peak_line_density[c];
    std::printf("column %d: bed phase peak %.2f (slab %.2f), time-mean peak %.2f; gas phase peak %.3f (%.3f)\n", c,
                pb, slab, time_mean_peak, pg, dilute);
    EXPECT_GE(pb, 0.9 * slab);
    EXPECT_LE(pb, 1.15 * slab);
    EXPECT_LT(time_mean_peak, 0.5 * pb);  // what a time-mean test would see: smeared
    EXPECT_GE(pg, 0.95 * dilute);
    EXPECT_LE(pg, 1.45 * dilute);
  }
  // Off without the drive's period.
  po.frames_per_period = 0;
  sv::ColumnProfileAccumulator off(po, w, h);
  off.add(f.view(), -1, 127, base_row);
  EXPECT_TRUE(off.result().phase_peak_line_density.empty());
}

TEST(PatternsOptions, ValidateNamesTheField) {
  sv::PatternOptions o;
  o.dense_fraction = 1.5;
  try {
    o.validate();
    FAIL() << "no throw";
  } catch (const shakelab::Error& e) {
    EXPECT_NE(std::string(e.what()).find("--dense-fraction"), std::string::npos) << e.what();
  }
  EXPECT_EQ(sv::column_edges(25, 10).size(), 3u);  // 5 px remainder = half a column: its own column
  EXPECT_EQ(sv::column_edges(24, 10).size(), 2u);  // 4 px joins the last column
  EXPECT_EQ(sv::column_edges(24, 10).back().second, 24);
}

}  // namespace
