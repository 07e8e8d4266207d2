// End-to-end tests of shakelab piv, piv-synth and piv-eval (tools/cmd_piv*.cpp):
// the commands work together, the file layout is as documented, and bad input
// gives one clear message naming the option or file, a non-zero exit and no output.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "shakelab/piv/evaluate.hpp"
#include "shakelab/piv/field_io.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
namespace sp = shakelab::piv;
using shakelab::test::run_cli;

namespace {
std::string P(const fs::path& p) { return p.string(); }
bool has(const std::vector<std::string>& names, const std::string& n) {
  return std::find(names.begin(), names.end(), n) != names.end();
}
}  // namespace

TEST(PivCli, SynthPivEvalRoundTrip) {
  const auto dir = shakelab::test::scratch_dir();
  auto r = run_cli({"piv-synth", "-o", P(dir / "s"), "--flow", "uniform", "--u", "2.25", "--v", "-1.5", "--width", "160",
                    "--height", "128", "--seed", "3"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run_cli({"piv", P(dir / "s_a.png"), P(dir / "s_b.png"), "-o", P(dir / "f.h5"), "-q", "--derived", "vorticity"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto names = shakelab::test::list_dir(dir);
  for (const char* n : {"f.h5", "f.csv", "f.png", "s_truth.h5"}) EXPECT_TRUE(has(names, n)) << n;
  const auto f = sp::read_field(P(dir / "f.h5"));
  const auto e = sp::compare_field(f, 160, 128, 16, [](double, double, double& u, double& v) {
    u = 2.25;
    v = -1.5;
  });
  EXPECT_LT(e.rms, 0.05);  // clean synthetic images: the library's accuracy bound
  shakelab::vision::H5Reader h5(P(dir / "f.h5"));
  EXPECT_EQ(h5.dims("/piv/u").size(), 3u);
  EXPECT_EQ(h5.dims("/piv/x").size(), 2u);
  EXPECT_TRUE(h5.exists("/piv/vorticity"));
  EXPECT_EQ(h5.attr_string("/piv", "subpixel"), "gauss3");
  r = run_cli({"piv-eval", P(dir / "f.h5"), P(dir / "s_truth.h5"), "--csv"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("rms_u_px"), std::string::npos);
}

TEST(PivCli, MovieStreamingAndCalibration) {
  const auto dir = shakelab::test::scratch_dir();
  auto r = run_cli({"piv-synth", "-o", P(dir / "m"), "--u", "1.0", "--v", "0.5", "--width", "128", "--height", "96",
                    "--frames", "5"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run_cli({"piv", P(dir / "m_%04d.png"), "-o", P(dir / "f.h5"), "-q", "--fps", "1000", "--px-per-mm", "10",
               "--particle-diameter-px", "4", "--shake-hz", "50", "--windows", "32,16"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  shakelab::vision::H5Reader h5(P(dir / "f.h5"));
  const auto d = h5.dims("/piv/u");
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[0], 4u);  // pairs (0,1) .. (3,4)
  const auto fa = h5.read<std::int64_t>("/piv/frame_a"), fb = h5.read<std::int64_t>("/piv/frame_b");
  EXPECT_EQ(fa, (std::vector<std::int64_t>{0, 1, 2, 3}));
  EXPECT_EQ(fb, (std::vector<std::int64_t>{1, 2, 3, 4}));
  const auto u = h5.read<float>("/piv/u"), um = h5.read<float>("/piv/u_m_per_s"), ud = h5.read<float>("/piv/u_d_per_tau");
  // 1 px/frame x 0.1 mm/px x 1000 frames/s = 0.1 m/s; in d/tau: 1 x 1000 / (4 x 50) = 5.
  const std::size_t n = d[1] * d[2], mid = n + d[2] * (d[1] / 2) + d[2] / 2;  // pair 1, central vector
  EXPECT_NEAR(um[mid], u[mid] * 0.1, 1e-6);
  EXPECT_NEAR(ud[mid], u[mid] * 5.0, 1e-5);
  EXPECT_NEAR(u[mid], 1.0, 0.05);
  EXPECT_EQ(h5.attr_int("/piv", "complete"), 1);
  // Pairs (i, i+2): still px per recording frame; one picture per pair with --plot.
  r = run_cli({"piv", P(dir / "m_%04d.png"), "-o", P(dir / "g.h5"), "-q", "--gap", "2", "--windows", "32,16", "--plot"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto g = sp::read_field(P(dir / "g.h5"), 1);
  EXPECT_NEAR(g.u[g.at(g.nx / 2, g.ny / 2)], 1.0, 0.05);
  const auto names = shakelab::test::list_dir(dir);
  for (const char* n : {"g_pair000000.png", "g_pair000002.png", "g_mean.png"}) EXPECT_TRUE(has(names, n)) << n;
  // Ensemble over the 3 pairs (i, i+2): one field.
  r = run_cli({"piv", P(dir / "m_%04d.png"), "-o", P(dir / "e.h5"), "-q", "--gap", "2", "--windows", "32,16",
               "--ensemble", "--no-pictures"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(sp::field_pairs(P(dir / "e.h5")), 1);
  const auto e = sp::read_field(P(dir / "e.h5"));
  EXPECT_NEAR(e.u[e.at(e.nx / 2, e.ny / 2)], 1.0, 0.05);
  EXPECT_NEAR(e.v[e.at(e.nx / 2, e.ny / 2)], 0.5, 0.05);
  shakelab::vision::H5Reader eh(P(dir / "e.h5"));
  EXPECT_EQ(eh.attr_int("/piv", "ensemble_pairs"), 3);
}

// A movie on 1, 2 and 3 threads (pairs analysed one at a time with the windows
// split, or whole pairs at once, piv::PairPipeline): the same file contents, bit for
// bit, pairs in order, and every pair's picture (drawn on the writer's thread from
// the pipeline's copy of image A).
TEST(PivCli, MovieFieldsIdenticalOnAnyThreadCount) {
  const auto dir = shakelab::test::scratch_dir();
  auto r = run_cli({"piv-synth", "-o", P(dir / "m"), "--flow", "rolls", "--width", "128", "--height", "96", "--frames",
                    "8", "--noise", "0.02"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::vector<std::vector<float>> u, v;
  std::vector<std::vector<std::uint8_t>> flag;
  for (const char* threads : {"1", "2", "3"}) {
    const auto out = dir / (std::string("t") + threads + ".h5");
    r = run_cli({"piv", P(dir / "m_%04d.png"), "-o", P(out), "-q", "--windows", "32,16", "--threads", threads,
                 "--plot"});
    ASSERT_EQ(r.exit_code, 0) << r.output;
    shakelab::vision::H5Reader h5(P(out));
    EXPECT_EQ(h5.read<std::int64_t>("/piv/frame_a"), (std::vector<std::int64_t>{0, 1, 2, 3, 4, 5, 6})) << threads;
    u.push_back(h5.read<float>("/piv/u"));
    v.push_back(h5.read<float>("/piv/v"));
    flag.push_back(h5.read<std::uint8_t>("/piv/flag"));
    const auto names = shakelab::test::list_dir(dir);
    for (int k = 0; k < 7; ++k) {
      char name[64];
      std::snprintf(name, sizeof name, "t%s_pair%06d.png", threads, k);
      EXPECT_TRUE(has(names, name)) << name;
    }
  }
  ASSERT_FALSE(u[0].empty());
  for (std::size_t t = 1; t < u.size(); ++t) {
    EXPECT_EQ(u[t], u[0]) << "threads " << t + 1;
    EXPECT_EQ(v[t], v[0]) << "threads " << t + 1;
    EXPECT_EQ(flag[t], flag[0]) << "threads " << t + 1;
  }
}

// The same movie as an HDF5 stack (piv-synth --h5: issue 14's own benchmark case,
// read on the producer thread with no prefetch thread) gives the PNG frames' fields
// bit for bit, on 1, 2 and 3 threads (pairs analysed whole, at once, on 2 and 3),
// in order, with every per-pair picture; the stack holds the PNGs' pixels.
TEST(PivCli, HdfStackMovieGivesThePngMoviesFieldsOnAnyThreadCount) {
  const auto dir = shakelab::test::scratch_dir();
  auto r = run_cli({"piv-synth", "-o", P(dir / "m"), "--flow", "rolls", "--width", "128", "--height", "96", "--frames",
                    "8", "--noise", "0.02", "--h5", P(dir / "m.h5")});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  {
    shakelab::vision::H5Reader stack(P(dir / "m.h5"));
    EXPECT_EQ(stack.dims("/frames"), (std::vector<hsize_t>{8, 96, 128}));
  }
  r = run_cli({"piv", P(dir / "m_%04d.png"), "-o", P(dir / "png.h5"), "-q", "--windows", "32,16", "--threads", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  shakelab::vision::H5Reader want(P(dir / "png.h5"));
  const auto u0 = want.read<float>("/piv/u"), v0 = want.read<float>("/piv/v");
  const auto flag0 = want.read<std::uint8_t>("/piv/flag");
  ASSERT_EQ(u0.size(), 7u * want.dims("/piv/u")[1] * want.dims("/piv/u")[2]);
  for (const char* threads : {"1", "2", "3"}) {
    const auto out = dir / (std::string("h") + threads + ".h5");
    r = run_cli({"piv", P(dir / "m.h5"), "-o", P(out), "-q", "--windows", "32,16", "--threads", threads, "--plot"});
    ASSERT_EQ(r.exit_code, 0) << r.output;
    shakelab::vision::H5Reader h5(P(out));
    EXPECT_EQ(h5.read<std::int64_t>("/piv/frame_a"), (std::vector<std::int64_t>{0, 1, 2, 3, 4, 5, 6})) << threads;
    EXPECT_EQ(h5.read<float>("/piv/u"), u0) << "threads " << threads;
    EXPECT_EQ(h5.read<float>("/piv/v"), v0) << "threads " << threads;
    EXPECT_EQ(h5.read<std::uint8_t>("/piv/flag"), flag0) << "threads " << threads;
    const auto names = shakelab::test::list_dir(dir);
    for (int k = 0; k < 7; ++k) {
      char name[64];
      std::snprintf(name, sizeof name, "h%s_pair%06d.png", threads, k);
      EXPECT_TRUE(has(names, name)) << name;
    }
  }
}

// piv-synth --h5: only an 8-bit stack named .h5; the message names the option.
TEST(PivCli, SynthStackRefusesWhatAnHdfStackCannotHold) {
  const auto dir = shakelab::test::scratch_dir();
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"--h5", P(dir / "m.h5"), "--bit-depth", "12"}, {"--h5", P(dir / "m.mkv")}}) {
    std::vector<std::string> all{"piv-synth", "-o", P(dir / "m"), "--width", "64", "--height", "64", "--frames", "3"};
    all.insert(all.end(), args.begin(), args.end());
    const auto r = run_cli(all);
    EXPECT_NE(r.exit_code, 0) << args.back();
    EXPECT_NE(r.output.find("--h5"), std::string::npos) << r.output;
  }
  EXPECT_FALSE(fs::exists(dir / "m.h5"));
}

// Bad input: one line naming the option or file, non-zero exit, nothing written.
TEST(PivCli, BadInputNamesTheProblemAndLeavesNoOutput) {
  const auto dir = shakelab::test::scratch_dir();
  ASSERT_EQ(run_cli({"piv-synth", "-o", P(dir / "a"), "--width", "128", "--height", "128"}).exit_code, 0);
  ASSERT_EQ(run_cli({"piv-synth", "-o", P(dir / "small"), "--width", "96", "--height", "128"}).exit_code, 0);
  ASSERT_EQ(run_cli({"piv-synth", "-o", P(dir / "deep"), "--width", "128", "--height", "128", "--bit-depth", "12"}).exit_code, 0);
  ASSERT_EQ(run_cli({"piv-synth", "-o", P(dir / "mask"), "--width", "64", "--height", "64"}).exit_code, 0);
  const auto before = shakelab::test::list_dir(dir);
  const std::string A = P(dir / "a_a.png"), B = P(dir / "a_b.png"), out = P(dir / "out.h5");
  struct Case {
    std::vector<std::string> args;
    std::string must_name;
  };
  const std::vector<Case> cases = {
      {{"piv", A, P(dir / "small_b.png"), "-o", out}, "small_b.png"},                  // sizes differ
      {{"piv", A, P(dir / "deep_b.png"), "-o", out}, "deep_b.png"},                    // bit depths differ
      {{"piv", A, B, "-o", out, "--windows", "256,32"}, "--windows"},                  // image < first window
      {{"piv", A, B, "-o", out, "--windows", "16,32"}, "--windows"},                   // growing list
      {{"piv", A, B, "-o", out, "--windows", "32,x"}, "--windows"},                    // not a list
      {{"piv", A, B, "-o", out, "--overlap", "1.0"}, "--overlap"},                     // outside [0, 1)
      {{"piv", A, B, "-o", out, "--overlap", "-0.1"}, "--overlap"},
      {{"piv", A, B, "-o", out, "--mask", P(dir / "mask_a.png")}, "--mask"},          // wrong size
      {{"piv", A, B, "-o", out, "--subpixel", "spline"}, "--subpixel"},
      {{"piv", A, P(dir / "missing.png"), "-o", out}, "missing.png"},
  };
  for (const auto& c : cases) {
    const auto r = run_cli(c.args);
    EXPECT_NE(r.exit_code, 0) << c.must_name;
    EXPECT_NE(r.output.find(c.must_name), std::string::npos) << r.output;
    EXPECT_EQ(shakelab::test::list_dir(dir), before) << "output left behind for " << c.must_name;
  }
}
