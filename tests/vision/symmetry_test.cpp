// Tests for libvision/src/symmetry.cpp: synthetic movies with known temporal
// symmetry, made here frame by frame (manufactured truth), through the analyser.
#include "shakelab/vision/symmetry.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <tuple>

#include "shakelab/vision/error.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/synthetic.hpp"
#include "test_support.hpp"

namespace sv = shakelab::vision;
using sv::TemporalClass;
using shakelab::test::test_seed;

namespace {

constexpr double kPi = std::numbers::pi;

// What moves in one part of the synthetic cell.
enum class Part { kWave, kGas, kBounce, kStatic };

// A 2-part cell, W x H px, with a static base plate below row base_row. The left
// part spans x < split_px, the right part the rest.
struct Scene {
  int width = 256, height = 128;
  int split_px = 128;
  Part left = Part::kGas, right = Part::kWave;
  double fps = 1000, shake_hz = 27.3;
  double drift = 0;        // f grows linearly by this fraction over the movie
  // Length in nominal periods: 30 (12 under the sanitizer preset's scale 0.25,
  // still above the 10 the method needs).
  double periods = std::max(12.0, 30 * shakelab::test::test_scale());
  double noise = 4;        // grey levels (8-bit), Gaussian
  int gas_disks = 25;
  std::uint64_t seed = 1;
  std::int64_t frames() const { return static_cast<std::int64_t>(std::lround(periods * fps / shake_hz)); }
};

constexpr int kBaseRow = 120;      // base plate top (rows 120..127 are the plate)
constexpr double kBedPx = 40;      // bed depth h0
constexpr double kWavePx = 12;     // standing-wave amplitude a
constexpr double kWaveLenPx = 64;  // wavelength 2 pi / k
constexpr double kJumpPx = 20;     // lift of the bouncing bed

class SceneMovie {
 public:
  explicit SceneMovie(const Scene& s) : s_(s), rng_(s.seed) {
    std::uniform_real_distribution<double> u(0, 1);
    for (int i = 0; i < s.gas_disks; ++i) {
      const double a = 2 * kPi * u(rng_);
      gas_.push_back({4 + u(rng_) * (s.split_px - 8), 4 + u(rng_) * (kBaseRow - 8), 2 * std::cos(a), 2 * std::sin(a)});
    }
  }
  // Drive phase 2 pi int_0^t f dt with f = f0 (1 + drift (t/T - 1/2)).
  double phase(std::int64_t frame) const {
    const double t = frame / s_.fps, T = s_.frames() / s_.fps;
    return 2 * kPi * s_.shake_hz * (t + s_.drift * (t * t / (2 * T) - t / 2));
  }
  void render(std::int64_t frame, sv::Image<std::uint16_t>& out) {
    img_.resize(s_.width, s_.height);
    img_.fill(20);
    for (int y = kBaseRow; y < s_.height; ++y)
      for (int x = 0; x < s_.width; ++x) img_(x, y) = 120;
    const double ph = phase(frame);
    for (int x = 0; x < s_.width; ++x) {
      const Part p = x < s_.split_px ? s_.left : s_.right;
      if (p == Part::kGas) continue;
      double bottom = 0, top = kBedPx;
      if (p == Part::kWave) {
        top = kBedPx + kWavePx * std::cos(2 * kPi * (x + 0.5 - s_.split_px) / kWaveLenPx) * std::cos(0.5 * ph);
      } else if (p == Part::kBounce) {
        bottom = kJumpPx * std::pow(std::max(0.0, std::sin(ph)), 1.5);
        top = bottom + kBedPx;
      }
      // Anti-aliased edges: a row's coverage by the bed [bottom, top] (heights up).
      for (int y = 0; y < kBaseRow; ++y) {
        const double z0 = kBaseRow - y - 1, z1 = kBaseRow - y;
        const double cover = std::clamp(std::min(z1, top) - std::max(z0, bottom), 0.0, 1.0);
        if (cover > 0) img_(x, y) = static_cast<std::uint8_t>(std::lround(20 + cover * 210));
      }
    }
    if (s_.left == Part::kGas || s_.right == Part::kGas) {
      for (; gas_frame_ < frame; ++gas_frame_)
        for (auto& g : gas_) {
          g.x += g.vx;
          g.y += g.vy;
          if (g.x < 4) g.x = 8 - g.x, g.vx = std::fabs(g.vx);
          if (g.x > s_.split_px - 4) g.x = 2 * (s_.split_px - 4) - g.x, g.vx = -std::fabs(g.vx);
          if (g.y < 4) g.y = 8 - g.y, g.vy = std::fabs(g.vy);
          if (g.y > kBaseRow - 4) g.y = 2 * (kBaseRow - 4) - g.y, g.vy = -std::fabs(g.vy);
        }
      disks_.clear();
      for (const auto& g : gas_) disks_.push_back({g.x, g.y, 4.0, 230});
      sv::draw_disks(img_, disks_, 1.0);
    }
    out.resize(s_.width, s_.height);
    std::normal_distribution<double> n(0, s_.noise);
    for (std::size_t i = 0; i < img_.size(); ++i)
      out.data()[i] = static_cast<std::uint16_t>(std::clamp(std::lround(img_.data()[i] + (s_.noise > 0 ? n(rng_) : 0)), 0L, 255L));
  }

 private:
  struct Gas {
    double x, y, vx, vy;
  };
  Scene s_;
  std::mt19937_64 rng_;
  std::vector<Gas> gas_;
  std::int64_t gas_frame_ = 0;
  std::vector<sv::Disk> disks_;
  sv::Image<std::uint8_t> img_;
};

sv::SymmetryOptions options_for(const Scene& s, double shake_hz) {
  sv::SymmetryOptions o;
  o.fps = s.fps;
  o.shake_hz = shake_hz;
  o.column_px = 8;
  return o;
}

sv::SymmetryResult analyse(const Scene& s, const sv::SymmetryOptions& o, sv::ColumnSignals* signals = nullptr) {
  SceneMovie movie(s);
  sv::SymmetryAnalyzer a(o, s.width, s.height);
  sv::Image<std::uint16_t> f;
  for (std::int64_t i = 0; i < s.frames(); ++i) {
    movie.render(i, f);
    a.add(f.view(), 8);
  }
  if (signals) *signals = a.signals();
  return a.finish();
}

std::string dump(const sv::SymmetryResult& r) {
  std::string s = "summary: " + sv::summarize(r, 0) + "\n";
  for (const auto& w : r.warnings) s += "warning: " + w + "\n";
  for (const auto& c : r.columns) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "x %3d-%3d %-12s raw %-12s S1 %.3f S2 %.3f mot %.4f half %.3f f %.3f bb %.3f\n",
                  c.begin_px, c.end_px, sv::to_string(c.cls), sv::to_string(c.raw_cls), c.similarity_1,
                  c.similarity_2, c.motion_rms, c.power_half, c.power_1, c.broadband);
    s += buf;
  }
  return s;
}

// Every column on each side has the expected class, and the two-segment boundary
// lies within two columns (16 px) of the truth, as the issue requires.
void expect_two_parts(const sv::SymmetryResult& r, const Scene& s, TemporalClass left, TemporalClass right) {
  if (std::getenv("SHAKELAB_VERBOSE")) std::printf("%s", dump(r).c_str());
  ASSERT_TRUE(r.determined) << dump(r);
  for (const auto& c : r.columns) {
    const TemporalClass want = c.end_px <= s.split_px ? left : right;
    EXPECT_EQ(c.cls, want) << "column x " << c.begin_px << "-" << c.end_px << "\n" << dump(r);
  }
  ASSERT_EQ(r.segments.size(), 2u) << dump(r);
  EXPECT_EQ(r.segments[0].cls, left);
  EXPECT_EQ(r.segments[1].cls, right);
  EXPECT_LE(std::abs(r.segments[1].begin_px - s.split_px), 16) << dump(r);
}

}  // namespace

TEST(Symmetry, StandingWaveBesideGasIsPeriod2BesideAsynchronous) {
  Scene s;
  s.seed = test_seed(1);
  const auto r = analyse(s, options_for(s, s.shake_hz));
  expect_two_parts(r, s, TemporalClass::kAsynchronous, TemporalClass::kPeriod2);
  const std::string sum = sv::summarize(r, 8.0);
  EXPECT_NE(sum.find("period-2 wave for x in 16\xE2\x80\x93" "32 d"), std::string::npos) << sum;
  EXPECT_NE(sum.find("asynchronous gas for x in 0\xE2\x80\x93" "16 d"), std::string::npos) << sum;
  // The wave's measures: similar after 2 tau, not after tau, a clear f/2 line.
  const auto& wave = r.columns.back();
  EXPECT_GT(wave.similarity_2, 0.9);
  EXPECT_LT(wave.similarity_1, 0.3);
  EXPECT_GT(wave.power_half, 0.5);
  // Broadband: the gas's power lies mostly outside the lines, the wave's inside.
  // (The lines are +-2 bins wide, so with few periods they cover much of a flat
  // spectrum too: compare the two parts rather than fix a level.)
  EXPECT_LT(wave.broadband, 0.05);
  EXPECT_GT(r.columns.front().broadband, 4 * wave.broadband + 0.1);
  EXPECT_EQ(r.frequency_hz.size() * r.columns.size(), r.spectrum.size());
}

TEST(Symmetry, BouncingBedBesideStaticBedIsPeriod1BesideStatic) {
  Scene s;
  s.left = Part::kBounce;
  s.right = Part::kStatic;
  s.split_px = 136;  // not on a column edge: the boundary column is mixed
  s.seed = test_seed(2);
  const auto r = analyse(s, options_for(s, s.shake_hz));
  ASSERT_TRUE(r.determined) << dump(r);
  for (const auto& c : r.columns) {
    if (c.end_px <= s.split_px) {
      EXPECT_EQ(c.cls, TemporalClass::kPeriod1) << dump(r);
    } else if (c.begin_px >= s.split_px) {
      EXPECT_EQ(c.cls, TemporalClass::kStatic) << dump(r);
    }
  }
  ASSERT_EQ(r.segments.size(), 2u) << dump(r);
  EXPECT_LE(std::abs(r.segments[1].begin_px - s.split_px), 16) << dump(r);
  EXPECT_GT(r.columns.front().similarity_1, 0.9);
}

TEST(Symmetry, BouncingBedBesideGasIsPeriod1BesideAsynchronous) {
  Scene s;
  s.right = Part::kBounce;
  s.seed = test_seed(6);
  const auto r = analyse(s, options_for(s, s.shake_hz));
  expect_two_parts(r, s, TemporalClass::kAsynchronous, TemporalClass::kPeriod1);
}

TEST(Symmetry, DriftOfOnePercentAndNoiseStillRight) {
  // 1000 fps at 27.3 Hz (36.63 frames per period, not an integer), f drifting by
  // 1 % over the movie, noise sigma 12 grey levels (5 % of the bed contrast).
  Scene s;
  s.drift = 0.01;
  s.noise = 12;
  s.seed = test_seed(3);
  const auto r = analyse(s, options_for(s, s.shake_hz));
  expect_two_parts(r, s, TemporalClass::kAsynchronous, TemporalClass::kPeriod2);
}

TEST(Symmetry, DriveFrequencyIsEstimatedFromTheDominantLine) {
  Scene s;
  s.left = Part::kBounce;
  s.right = Part::kBounce;
  s.periods = 30;  // the frequency tolerance below is stated for 30 periods
  s.seed = test_seed(4);
  sv::ColumnSignals sig;
  const auto first = analyse(s, options_for(s, 0), &sig);
  EXPECT_FALSE(first.determined);  // similarity needs f during the pass
  ASSERT_TRUE(first.drive.found) << first.drive.note;
  // 30 periods in the record: one FFT bin is f/30 (3.3 %); the log-parabolic peak
  // interpolation is good to a few hundredths of a bin, so 0.5 % is a safe bound.
  EXPECT_NEAR(first.drive.shake_hz, s.shake_hz, 0.005 * s.shake_hz);
  const auto again = analyse(s, options_for(s, first.drive.shake_hz));
  ASSERT_TRUE(again.determined) << dump(again);
  for (const auto& c : again.columns) EXPECT_EQ(c.cls, TemporalClass::kPeriod1) << dump(again);
}

TEST(Symmetry, TooFewPeriodsIsUndeterminedWithAWarning) {
  Scene s;
  s.periods = 5;
  const auto r = analyse(s, options_for(s, s.shake_hz));
  EXPECT_FALSE(r.determined);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.front().find("periods recorded"), std::string::npos) << r.warnings.front();
  for (const auto& c : r.columns) EXPECT_EQ(c.cls, TemporalClass::kUndetermined);
  EXPECT_NE(sv::summarize(r, 0).find("undetermined"), std::string::npos);
}

TEST(Symmetry, FrameRateBelowFourTimesTheDriveIsUndetermined) {
  Scene s;
  s.fps = 100;  // 3.66 frames per period at 27.3 Hz
  const auto r = analyse(s, options_for(s, s.shake_hz));
  EXPECT_FALSE(r.determined);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.front().find("below 4 x the drive"), std::string::npos) << r.warnings.front();
  for (const auto& c : r.columns) EXPECT_EQ(c.cls, TemporalClass::kUndetermined);
}

TEST(Symmetry, UnknownUndetectableDriveIsUndetermined) {
  Scene s;
  s.left = Part::kStatic;
  s.right = Part::kStatic;
  const auto r = analyse(s, options_for(s, 0));
  EXPECT_FALSE(r.determined);
  EXPECT_FALSE(r.drive.found);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.front().find("not detectable"), std::string::npos) << r.warnings.front();
  for (const auto& c : r.columns) EXPECT_EQ(c.cls, TemporalClass::kUndetermined);
}

TEST(Symmetry, ShortRunsBetweenEqualRunsAreAbsorbed) {
  using C = TemporalClass;
  std::vector<sv::ColumnMeasures> cols;
  const C seq[] = {C::kPeriod2, C::kPeriod2, C::kPeriod2, C::kStatic, C::kPeriod2, C::kPeriod2,
                   C::kAsynchronous, C::kAsynchronous, C::kAsynchronous, C::kPeriod1};
  for (int i = 0; i < 10; ++i) {
    sv::ColumnMeasures m;
    m.begin_px = 4 * i;
    m.end_px = 4 * i + 4;
    m.cls = m.raw_cls = seq[i];
    cols.push_back(m);
  }
  const auto seg = sv::segment_columns(cols, 3);
  ASSERT_EQ(seg.size(), 3u);  // the node column joins its wave; the edge run stays
  EXPECT_EQ(seg[0].cls, C::kPeriod2);
  EXPECT_EQ(seg[0].end_px, 24);
  EXPECT_EQ(cols[3].cls, C::kPeriod2);
  EXPECT_EQ(cols[3].raw_cls, C::kStatic);
  EXPECT_EQ(seg[2].cls, C::kPeriod1);
}

TEST(Symmetry, WaveNodesMovingWithTheBaseJoinTheWave) {
  using C = TemporalClass;
  // 5 period-2, 4 period-1 (a node, wider than min_segment_columns), 6 period-2,
  // then a period-1 run at the edge: a real period-1 bed, not a node.
  std::vector<C> seq;
  for (auto [c, n] : {std::pair{C::kPeriod2, 5}, {C::kPeriod1, 4}, {C::kPeriod2, 6}, {C::kPeriod1, 7}})
    seq.insert(seq.end(), n, c);
  std::vector<sv::ColumnMeasures> cols(seq.size());
  for (std::size_t i = 0; i < seq.size(); ++i) {
    cols[i].begin_px = static_cast<int>(i) * 4;
    cols[i].end_px = cols[i].begin_px + 4;
    cols[i].cls = cols[i].raw_cls = seq[i];
  }
  const auto seg = sv::segment_columns(cols, 3);
  ASSERT_EQ(seg.size(), 2u);
  EXPECT_EQ(seg[0].cls, C::kPeriod2);
  EXPECT_EQ(seg[0].last_column, 14);
  EXPECT_EQ(seg[1].cls, C::kPeriod1);
}

// The analyser thresholds inline for Otsu/fixed levels; the heights must equal
// those from vision::binarize's image (the reference), with and without --invert.
TEST(Symmetry, InlineThresholdMatchesBinarize) {
  Scene s;
  SceneMovie movie(s);
  sv::Image<std::uint16_t> f;
  movie.render(7, f);
  for (bool invert : {false, true})
    for (auto method : {sv::ThresholdMethod::kOtsu, sv::ThresholdMethod::kFixed}) {
      sv::SymmetryOptions o = options_for(s, s.shake_hz);
      o.binarize.method = method;
      o.binarize.level = 0.3;
      o.binarize.invert = invert;
      o.region = {10, 125};
      sv::SymmetryAnalyzer a(o, s.width, s.height);
      a.add(f.view(), 8);
      sv::Image<std::uint8_t> bin;
      sv::binarize(f.view().sub({0, 10, s.width, 115}), 8, o.binarize, bin);
      for (int c = 0; c < a.columns(); ++c) {
        double n = 0, m = 0;
        for (int y = 0; y < bin.height(); ++y)
          for (int x = 8 * c; x < 8 * c + 8; ++x)
            if (bin(x, y)) n += 1, m += bin.height() - y - 0.5;
        // float storage of a height of at most 115 px: 1e-4 px is float rounding.
        EXPECT_NEAR(a.signals().com_px[c], n > 0 ? m / n : 0.0, 1e-4) << "column " << c << " invert " << invert;
      }
    }
}

TEST(Symmetry, FastHistogramEqualsTheReference) {
  std::mt19937_64 rng(test_seed(5));
  std::uniform_int_distribution<int> u(0, 5000);
  sv::Image<std::uint16_t> img(37, 11);  // width not a multiple of 4
  for (std::size_t i = 0; i < img.size(); ++i) img.data()[i] = static_cast<std::uint16_t>(u(rng));
  for (int bits : {8, 12, 16})
    EXPECT_EQ(sv::detail::fast_histogram(img.view(), bits), sv::histogram(img.view(), bits)) << bits;
}

TEST(Symmetry, OptionsAreValidatedNamingTheField) {
  sv::SymmetryOptions o;
  try {
    o.validate();
    FAIL() << "fps 0 accepted";
  } catch (const shakelab::Error& e) {
    EXPECT_NE(std::string(e.what()).find("--fps"), std::string::npos) << e.what();
  }
  o.fps = 1000;
  o.column_px = 0;
  try {
    o.validate();
    FAIL() << "column 0 accepted";
  } catch (const shakelab::Error& e) {
    EXPECT_NE(std::string(e.what()).find("--column-px"), std::string::npos) << e.what();
  }
  o.column_px = 8;
  o.region = {100, 200};
  EXPECT_THROW(sv::SymmetryAnalyzer(o, 64, 150), shakelab::Error);
}

// End to end: shakelab synth-bed (period-2 wave right, gas left, moving base) then
// shakelab symmetry, with and without --shake-hz.
TEST(SymmetryCli, SyntheticBedGivesWaveBesideGasAndAPicture) {
  using shakelab::test::run_cli;
  const auto dir = shakelab::test::scratch_dir();
  const std::string movie = (dir / "bed.h5").string();
  // 450 frames at 1000 fps, 27.3 Hz: 12.3 periods, just above the 10 required.
  auto mk = run_cli({"synth-bed", "-o", movie, "--frames", "450", "--width", "256", "--height", "256", "--gas", "60",
                     "-q"});
  ASSERT_EQ(mk.exit_code, 0) << mk.output;
  const std::string out = (dir / "sym.h5").string();
  auto r = run_cli({"symmetry", movie, "--shake-hz", "27.3", "--particle-diameter-px", "5", "--column-d", "2", "-o",
                    out, "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("period-2 wave for x in"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("asynchronous gas for x in 0"), std::string::npos) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "sym.png"));
  sv::H5Reader h5(out);
  const auto cls = h5.read<std::int8_t>("/symmetry/class");
  ASSERT_EQ(cls.size(), 26u);  // 256 px in 10 px columns, the 6 px remainder its own column
  EXPECT_EQ(cls.front(), static_cast<std::int8_t>(TemporalClass::kAsynchronous));
  // (The last few px hold no wave disks, only the moving base: period 1 there.)
  EXPECT_EQ(cls[19], static_cast<std::int8_t>(TemporalClass::kPeriod2));
  EXPECT_EQ(h5.attr_int("/symmetry", "complete"), 1);
  EXPECT_EQ(h5.attr_string("/symmetry", "shake_hz_source"), "given");
  EXPECT_EQ(h5.dims("/symmetry/signals/surface_height_px"), (std::vector<hsize_t>{450, 26}));
  for (const auto& name : shakelab::test::list_dir(dir)) EXPECT_EQ(name.find(".partial"), std::string::npos) << name;

  // Without --shake-hz: the base's line gives f, reported, and the same answer.
  const std::string est = (dir / "est.h5").string();
  auto e = run_cli({"symmetry", movie, "--particle-diameter-px", "5", "--column-d", "2", "-o", est, "--no-pictures",
                    "-q"});
  ASSERT_EQ(e.exit_code, 0) << e.output;
  EXPECT_NE(e.output.find("drive frequency estimated as 27."), std::string::npos) << e.output;
  EXPECT_NE(e.output.find("period-2 wave for x in"), std::string::npos) << e.output;
  sv::H5Reader h5e(est);
  EXPECT_EQ(h5e.attr_string("/symmetry", "shake_hz_source"), "estimated");
  // 12 periods: one bin is f/12 (8 %); interpolation gets within a tenth of a bin.
  EXPECT_NEAR(h5e.attr_double("/symmetry", "shake_hz"), 27.3, 0.01 * 27.3);
  EXPECT_FALSE(std::filesystem::exists(dir / "est.png"));
}

TEST(SymmetryCli, BadOptionsFailWithOneLineAndNoOutput) {
  using shakelab::test::run_cli;
  const auto dir = shakelab::test::scratch_dir();
  const std::string movie = (dir / "bed.h5").string();
  ASSERT_EQ(run_cli({"synth-bed", "-o", movie, "--frames", "20", "--width", "64", "--height", "256", "-q"}).exit_code, 0);
  const std::string out = (dir / "sym.h5").string();
  auto r = run_cli({"symmetry", movie, "--shake-hz", "27.3", "--column-d", "2", "-o", out});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--column-d"), std::string::npos) << r.output;
  r = run_cli({"symmetry", movie, "--shake-hz", "27.3", "--rows", "0:999", "-o", out});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--rows"), std::string::npos) << r.output;
  r = run_cli({"symmetry", (dir / "missing.h5").string(), "--shake-hz", "27.3", "-o", out});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("missing.h5"), std::string::npos) << r.output;
  EXPECT_EQ(shakelab::test::list_dir(dir), std::vector<std::string>{"bed.h5"});
}

// ---------------------------------------------------------------- granular beds (issue 16)

// The scalar-series measures have the meaning of the block similarity: a motion at f
// repeats after tau (S = 1), one at f/2 is reversed after tau (S = -1) and repeats
// after 2 tau; white noise has no memory (S ~ 0) and no coherent motion.
TEST(SymmetrySeries, MeasuresOfPureMotionsAndOfNoise) {
  const double fps = 1000, f = 27.3;
  const std::int64_t n = 1100;  // 30 periods
  sv::SeriesMeasurer m(n, fps, f, 0.02);
  std::vector<double> h1(n), h2(n), hn(n);
  std::mt19937_64 rng(test_seed(7));
  std::normal_distribution<double> g(0, 1);
  for (std::int64_t t = 0; t < n; ++t) {
    h1[t] = 5 * std::sin(2 * kPi * f * t / fps);
    h2[t] = 5 * std::cos(kPi * f * t / fps);
    hn[t] = g(rng);
  }
  const auto a = m.measure(h1), b = m.measure(h2), c = m.measure(hn);
  // Linear interpolation over tau = 36.63 frames of a sine sampled 36.6 times per
  // period errs by < (2 pi / 36.6)^2 / 8 ~ 0.4 % of its amplitude.
  EXPECT_NEAR(a.similarity_1, 1, 0.01);
  EXPECT_NEAR(a.similarity_2, 1, 0.01);
  EXPECT_GT(a.power_1, 0.95);
  EXPECT_NEAR(b.similarity_1, -1, 0.02);
  EXPECT_NEAR(b.similarity_2, 1, 0.01);
  EXPECT_GT(b.power_half, 0.95);
  // Noise: the frame L earlier is interpolated, (1 - w) h_a + w h_b, whose variance
  // is ((1 - w)^2 + w^2) var, so S(L) = w (1 - w) instead of 0: 0.233 at tau = 36.63
  // frames (w = 0.63), 0.192 at 2 tau (w = 0.26); the s.d. over ~1000 frames is
  // ~1/sqrt(1000) = 0.03, so 0.1 is three of them. (Signals smooth over a frame
  // have no such bias; a gas's S is raised by at most 0.25.)
  EXPECT_NEAR(c.similarity_1, 0.233, 0.1);
  EXPECT_NEAR(c.similarity_2, 0.192, 0.1);
  EXPECT_LT(c.motion_rms, 0.2);  // sqrt(|lag-1 covariance|) of unit noise ~ sqrt(0.03)
  EXPECT_GT(c.broadband, 0.5);
  // A motion at f (4.7 % of the time in the motion's amplitude units per frame) is
  // coherent: motion_rms ~ its s.d. 5 / sqrt(2) = 3.5.
  EXPECT_NEAR(a.motion_rms, 3.54, 0.1);
}

namespace {

// One frame: a packed bed of disks (radius 4 px) from the base row up to bed_px,
// with random holes (a fraction `holes` of the places left empty: 15 % leaves
// whole rows of a 4-grain column half empty now and then), and `gas` disks
// high above it.
sv::Image<std::uint16_t> bed_frame(int w, int h, double base_row, double bed_px, double holes, int gas,
                                   std::uint64_t seed, std::uint8_t bg = 20, std::uint8_t grain = 230) {
  sv::Image<std::uint8_t> img;
  img.resize(w, h);
  img.fill(bg);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<sv::Disk> disks;
  for (double z = 4; z + 4 <= bed_px + 0.01; z += 7)
    for (double x = 4 + (static_cast<int>(z) % 2) * 3.5; x + 4 <= w; x += 8)
      if (u(rng) >= holes) disks.push_back({x, base_row - z, 4.0, grain});
  for (int i = 0; i < gas; ++i) disks.push_back({4 + u(rng) * (w - 8), base_row - bed_px - 40 - u(rng) * 40, 4.0, grain});
  sv::draw_disks(img, disks, 1.0);
  sv::Image<std::uint16_t> out;
  out.resize(w, h);
  for (std::size_t i = 0; i < img.size(); ++i) out.data()[i] = img.data()[i];
  return out;
}

}  // namespace

// The dense-bed surface and the bed's centre of mass ignore grains flying above a gap
// and holes between grains; the old topmost-quantile surface and the plain centre of
// mass do not.
TEST(SymmetryBed, DenseSurfaceIgnoresSparseGasAndHoles) {
  sv::SymmetryOptions o;
  o.fps = 1000;
  o.column_px = 32;
  o.grain_px = 8;
  sv::SymmetryAnalyzer a(o, 128, 200);
  const double base = 190, bed = 46;
  a.add(bed_frame(128, 200, base, bed, 0.15, 12, test_seed(3)).view(), 8, base);
  const auto& s = a.signals();
  for (int c = 0; c < s.columns; ++c) {
    // The top layer's disks reach bed +- 3.5 px (rows alternate by half a spacing);
    // the smoothed profile's half level lies within a grain radius of that edge, or
    // one layer (7 px) lower where holes took half of the top layer's grains.
    EXPECT_NEAR(s.bed_surface_px[c], bed - 2, 7.5) << "column " << c;
    // A uniform bed from 0 to ~bed has its centre at ~bed / 2; holes move it by
    // less than a grain radius.
    EXPECT_NEAR(s.bed_com_px[c], bed / 2, 4) << "column " << c;
  }
  // Twelve gas disks 40-80 px above the bed (~1/10 of the solid pixels) pull the
  // plain centre of mass up by several px in some column.
  double worst = 0;
  for (int c = 0; c < s.columns; ++c) worst = std::max(worst, s.com_px[c] - (200 - base) - s.bed_com_px[c]);
  EXPECT_GT(worst, 4);
}

// A bed seen through a deep cell: disks at random positions (a Boolean model, as
// grains at random depths project), a dense layer (line density tau = 4 grain
// cross-sections per px of a row, coverage 1 - exp(-4) = 0.98) 0-40 px above the
// base under a loose one (tau = 1.2, coverage 0.70) 40-80 px up. By the number of
// grains the loose layer is 30 % as dense, below the dense-bed rule's half; by
// coverage it is 71 % of the densest row, so the coverage-weighted bed takes it in
// and its centre of mass rises towards the loose grains. Weighing rows by
// -ln(1 - c) (bed_line_density) undoes the projection's saturation.
TEST(SymmetryBed, LineDensityUndoesTheDepthProjection) {
  const int w = 128, h = 140;
  const double base = 130, r = 4;
  std::mt19937_64 rng(test_seed(41));
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<sv::Disk> disks;
  const double area = kPi * r * r;
  auto layer = [&](double z0, double z1, double tau) {
    const int n = static_cast<int>(std::lround(tau / area * w * (z1 - z0)));
    for (int i = 0; i < n; ++i) disks.push_back({u(rng) * w, base - (z0 + u(rng) * (z1 - z0)), r, 230});
  };
  layer(r, 40, 4);
  layer(40, 80, 1.2);
  sv::Image<std::uint8_t> img;
  img.resize(w, h);
  img.fill(20);
  sv::draw_disks(img, disks, 1.0);
  sv::Image<std::uint16_t> frame;
  frame.resize(w, h);
  for (std::size_t i = 0; i < img.size(); ++i) frame.data()[i] = img.data()[i];
  sv::SymmetryOptions o;
  o.fps = 1000;
  o.column_px = w;
  o.grain_px = 2 * r;
  sv::SymmetryAnalyzer cov(o, w, h);
  o.bed_line_density = true;
  sv::SymmetryAnalyzer lin(o, w, h);
  cov.add(frame.view(), 8, base);
  lin.add(frame.view(), 8, base);
  // The dense layer's centres lie uniformly in 4-40 px: its centre of mass is ~22 px
  // (disks reach a radius above and below); its surface ~40 px (where the smoothed
  // line density falls to half; the loose layer's disks blur the edge by a radius).
  EXPECT_NEAR(lin.signals().bed_com_px[0], 22, 3) << "coverage-weighted: " << cov.signals().bed_com_px[0];
  EXPECT_NEAR(lin.signals().bed_surface_px[0], 40, 6) << "coverage-weighted: " << cov.signals().bed_surface_px[0];
  // Coverage: the loose layer counts as bed (surface near its top at ~80 px) and lifts
  // the centre of mass by a third of the dense layer's height or more.
  EXPECT_GT(cov.signals().bed_surface_px[0], 70);
  EXPECT_GT(cov.signals().bed_com_px[0], 30) << "line-weighted: " << lin.signals().bed_com_px[0];
  // bed_fill is the covered fraction's maximum with either weight.
  EXPECT_FLOAT_EQ(lin.signals().bed_fill[0], cov.signals().bed_fill[0]);
  EXPECT_GT(cov.signals().bed_fill[0], 0.95);
}

// Heights are in the box frame when the base row is given: the same bed on a base
// 17.5 px higher gives the same bed signals.
TEST(SymmetryBed, BaseRowGivesTheContainerFrame) {
  sv::SymmetryOptions o;
  o.fps = 1000;
  o.column_px = 16;
  o.grain_px = 8;
  sv::SymmetryAnalyzer a(o, 64, 160);
  a.add(bed_frame(64, 160, 150, 30, 0, 0, 5).view(), 8, 150);
  a.add(bed_frame(64, 160, 132.5, 30, 0, 0, 5).view(), 8, 132.5);
  const auto& s = a.signals();
  for (int c = 0; c < s.columns; ++c) {
    // Disk edges are drawn anti-aliased at sub-pixel positions: the binary image
    // shifts by whole pixels, so heights agree to ~half a pixel.
    EXPECT_NEAR(s.bed_surface_px[s.columns + c], s.bed_surface_px[c], 0.75) << c;
    EXPECT_NEAR(s.bed_com_px[s.columns + c], s.bed_com_px[c], 0.75) << c;
  }
}

// Two species: dark and light grains on a mid-grey background are both solid with
// the two-sided threshold; with Otsu alone one of them is lost.
TEST(SymmetryBed, TwoSidedThresholdSeesDarkAndLightGrains) {
  sv::Image<std::uint8_t> img;
  img.resize(64, 100);
  img.fill(90);
  std::vector<sv::Disk> d;
  for (double x = 4; x + 4 <= 64; x += 8) {
    d.push_back({x, 95, 4.0, 35});   // a dark row at the bottom
    d.push_back({x, 87, 4.0, 220});  // a light row on it
  }
  sv::draw_disks(img, d, 1.0);
  sv::Image<std::uint16_t> f;
  f.resize(64, 100);
  for (std::size_t i = 0; i < img.size(); ++i) f.data()[i] = img.data()[i];
  sv::SymmetryOptions o;
  o.fps = 1000;
  o.column_px = 64;
  o.grain_px = 8;
  o.two_sided = true;
  sv::SymmetryAnalyzer two(o, 64, 100);
  two.add(f.view(), 8);
  o.two_sided = false;
  sv::SymmetryAnalyzer one(o, 64, 100);
  one.add(f.view(), 8);
  // Both rows: the dense bed reaches the light row's top, 16 px, and its centre is
  // ~8 px up; one species alone gives a bed 8 px thick.
  EXPECT_NEAR(two.signals().bed_surface_px[0], 16, 1.5);
  EXPECT_NEAR(two.signals().bed_com_px[0], 8, 1.5);
  EXPECT_LT(one.signals().bed_surface_px[0] - one.signals().bed_com_px[0], 6);
}

TEST(SymmetryBed, ClassAgreementCountsEqualColumns) {
  sv::SymmetryResult a, b;
  for (int i = 0; i < 4; ++i) {
    sv::ColumnMeasures m;
    m.cls = i < 3 ? TemporalClass::kPeriod2 : TemporalClass::kPeriod1;
    a.columns.push_back(m);
    m.cls = TemporalClass::kPeriod2;
    b.columns.push_back(m);
  }
  EXPECT_DOUBLE_EQ(sv::class_agreement(a, b), 0.75);
  b.columns.pop_back();
  EXPECT_TRUE(std::isnan(sv::class_agreement(a, b)));
}

// A node whose measures decide nothing (undetermined: alike after 2 tau, without the
// f/2 line) between two wave runs is part of the wave, as a period-1 node is.
TEST(Symmetry, UndeterminedNodesJoinTheWave) {
  using C = TemporalClass;
  std::vector<C> seq;
  // The node: period-1 columns next to an undetermined one (as the particles see
  // the shared wave's node at 81-84 d).
  for (auto [c, n] : {std::pair{C::kPeriod2, 6}, {C::kPeriod1, 3}, {C::kUndetermined, 1}, {C::kPeriod2, 6},
                      {C::kAsynchronous, 6}})
    seq.insert(seq.end(), n, c);
  std::vector<sv::ColumnMeasures> cols(seq.size());
  for (std::size_t i = 0; i < seq.size(); ++i) {
    cols[i].begin_px = static_cast<int>(i) * 4;
    cols[i].end_px = cols[i].begin_px + 4;
    cols[i].cls = cols[i].raw_cls = seq[i];
  }
  const auto seg = sv::segment_columns(cols, 3);
  ASSERT_EQ(seg.size(), 2u);
  EXPECT_EQ(seg[0].cls, C::kPeriod2);
  EXPECT_EQ(seg[0].last_column, 15);
  EXPECT_EQ(cols[9].raw_cls, C::kUndetermined);
  EXPECT_EQ(cols[7].cls, C::kPeriod2);
}

// The kinematic cases in the container frame (the base row given for every frame, so
// the bed's centre of mass decides): the same classes and boundaries as the
// grey-level blocks give without it. Thresholds are not changed for this.
TEST(SymmetryBed, KinematicCasesInTheContainerFrame) {
  for (auto [left, right, want_l, want_r] :
       {std::tuple{Part::kGas, Part::kWave, TemporalClass::kAsynchronous, TemporalClass::kPeriod2},
        std::tuple{Part::kBounce, Part::kStatic, TemporalClass::kPeriod1, TemporalClass::kStatic}}) {
    Scene s;
    s.left = left;
    s.right = right;
    SceneMovie movie(s);
    sv::SymmetryAnalyzer a(options_for(s, s.shake_hz), s.width, s.height);
    sv::Image<std::uint16_t> f;
    for (std::int64_t i = 0; i < s.frames(); ++i) {
      movie.render(i, f);
      a.add(f.view(), 8, kBaseRow);
    }
    const auto r = a.finish();
    EXPECT_TRUE(r.container_frame);
    expect_two_parts(r, s, want_l, want_r);
  }
}
