// End-to-end checks every command inherits (issue 15): the format-string hole,
// outputs that would destroy an input or each other, concurrent runs of the same
// output, the exit-code table, and a full file system.
#include "guard.hpp"

#include <cmath>
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <csignal>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "shakelab/core/output_file.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "test_support.hpp"

namespace shakelab::tools {
namespace {

namespace fs = std::filesystem;

// A short movie in the scratch directory (never the source tree: these tests try
// to make commands overwrite their input).
fs::path scratch_movie(const fs::path& dir) {
  const fs::path src = fs::path(SHAKELAB_SOURCE_DIR) / "sample_data" / "synthetic_bed.mkv";
  const fs::path movie = dir / "movie.mkv";
  fs::copy_file(src, movie);
  return movie;
}

std::uintmax_t size_of(const fs::path& p) { return fs::file_size(p); }

TEST(Guard, PatternsWithNonIntegerOrTwoFieldsAreRefusedNamingThePattern) {
  const auto dir = test::scratch_dir();
  fs::create_directory(dir / "seq");
  const auto movie = scratch_movie(dir);
  for (const std::string pat : {"seq/img_%s.png", "seq/img_%n.png", "seq/img_%d_%d.png"}) {
    auto r = test::run_cli({"info", (dir / pat).string()});
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("img_%"), std::string::npos) << r.output;
    r = test::run_cli({"binarize", movie.string(), "--frames", "0:3", "-q", "-o", (dir / pat).string()});
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("output pattern"), std::string::npos) << r.output;
  }
  // Nothing was written, not even a partial directory with "(null)" names.
  EXPECT_TRUE(test::list_dir(dir / "seq").empty());
}

TEST(Guard, OutputsThatAreAnInputOrEachOtherAreRefusedBeforeAnyWork) {
  const auto dir = test::scratch_dir();
  const auto movie = scratch_movie(dir);
  const auto before = size_of(movie);
  fs::create_hard_link(movie, dir / "link.mkv");
  const std::vector<std::vector<std::string>> cases{
      {"binarize", movie.string(), "-q", "-o", movie.string()},
      {"binarize", movie.string(), "-q", "-o", (dir / "link.mkv").string()},  // a hard link of the input
      {"binarize", movie.string(), "-q", "-o", (dir / "." / "movie.mkv").string()},
      {"profile", movie.string(), "--strip-y", "10:20", "-q", "-o", (dir / "p.h5").string(), "--csv", movie.string()},
      {"profile", movie.string(), "--strip-y", "10:20", "-q", "-o", (dir / "p.h5").string(), "--plot", movie.string()},
      {"profile", movie.string(), "--strip-y", "10:20", "-q", "-o", (dir / "p.h5").string(), "--csv",
       (dir / "p.h5").string()},
      {"symmetry", movie.string(), "-q", "-o", movie.string()},
      {"piv", movie.string(), "-q", "-o", movie.string()},
  };
  for (const auto& args : cases) {
    const auto r = test::run_cli(args);
    EXPECT_EQ(r.exit_code, 1) << args[0] << ": " << r.output;
    EXPECT_TRUE(r.output.find("refusing to overwrite an input") != std::string::npos ||
                r.output.find("are the same file") != std::string::npos)
        << r.output;
  }
  EXPECT_EQ(size_of(movie), before);
  EXPECT_FALSE(fs::exists(dir / "p.h5"));
  // simulate: the scene as output, and the checkpoint as the output or its partial.
  const auto scene = dir / "s.toml";
  std::ofstream(scene) << "[box]\nlength_d = 10\n[fill]\nglass_layers = 0.5\nsteel_layers = 0.5\n[run]\nperiods = 1\n";
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"simulate", scene.string(), "-q", "-o", scene.string()},
           {"simulate", scene.string(), "-q", "-o", (dir / "r.h5").string(), "--checkpoint", (dir / "r.h5").string()},
           {"simulate", scene.string(), "-q", "-o", (dir / "r.h5").string(), "--checkpoint",
            (dir / "r.partial.h5").string()}}) {
    const auto r = test::run_cli(args);
    EXPECT_EQ(r.exit_code, 1) << r.output;
  }
  EXPECT_FALSE(fs::exists(dir / "r.h5"));
  // A missing output directory is reported before any work (not after the run).
  const auto r = test::run_cli({"simulate", scene.string(), "-q", "-o", (dir / "r.h5").string(), "--checkpoint",
                                (dir / "no_such_dir" / "c.h5").string()});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("no_such_dir"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("simulate:"), std::string::npos) << "the run started: " << r.output;
}

// The side outputs a command derives from -o when none is named (OUTPUT_mean.csv,
// OUTPUT.ckpt.h5, pictures, ...) are checked up front like named ones: one case
// per command of side_outputs(), each an input or a named output lying exactly where
// a default side output would go. The input is a copy of the movie under that name
// (only its existence matters: the check runs before anything is opened).
// A pipe as input (`<(...)`, /dev/stdin, a FIFO) is refused naming it, before any
// reader opens it: the first open would wait for a writer for ever.
TEST(Guard, InputsThatArePipesAreRefusedNamingThem) {
  const auto dir = test::scratch_dir();
  const std::string fifo_h5 = (dir / "movie.h5").string(), fifo_png = (dir / "a.png").string();
  ASSERT_EQ(::mkfifo(fifo_h5.c_str(), 0600), 0);
  ASSERT_EQ(::mkfifo(fifo_png.c_str(), 0600), 0);
  const auto movie = scratch_movie(dir);
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases{
      {{"info", fifo_h5}, fifo_h5},
      {{"piv", fifo_png, movie.string(), "-q", "-o", (dir / "v.h5").string()}, fifo_png},
      {{"symmetry", fifo_h5, "-q", "-o", (dir / "s.h5").string()}, fifo_h5},
  };
  for (const auto& [args, named] : cases) {
    const auto r = test::run_cli(args);
    EXPECT_EQ(r.exit_code, 1) << args[0] << ": " << r.output;
    EXPECT_NE(r.output.find("'" + named + "' is a pipe (FIFO), not a regular file"), std::string::npos) << r.output;
  }
  EXPECT_FALSE(fs::exists(dir / "v.h5"));
  EXPECT_FALSE(fs::exists(dir / "s.h5"));
}

TEST(Guard, DefaultSideOutputsAreCheckedUpFront) {
  const auto dir = test::scratch_dir();
  const auto movie = scratch_movie(dir);
  const auto as_input = [&](const std::string& name) {
    fs::copy_file(movie, dir / name, fs::copy_options::overwrite_existing);
    return (dir / name).string();
  };
  const auto d = [&](const std::string& name) { return (dir / name).string(); };
  fs::create_directory(dir / "sweep");
  const auto scene = dir / "s.toml";
  std::ofstream(scene) << "[box]\nlength_d = 10\n[fill]\nglass_layers = 0.5\nsteel_layers = 0.5\n[run]\nperiods = 1\n";
  std::ofstream(dir / "r.ckpt.h5") << "[box]\nlength_d = 10\n[fill]\nglass_layers = 0.5\n";  // a scene under that name
  struct Case {
    std::vector<std::string> args;
    std::string default_name;  // the derived output that collides
  };
  const std::vector<Case> cases{
      {{"profile", as_input("p_mean.csv"), "--strip-y", "10:20", "-q", "-o", d("p.h5")}, "p_mean.csv"},
      {{"profile", movie.string(), "--strip-y", "10:20", "-q", "-o", d("p.h5"), "--csv", d("p_mean.png")}, "p_mean.png"},
      {{"profile", as_input("p_spacetime.png"), "--strip-y", "10:20", "-q", "-o", d("p.h5")}, "p_spacetime.png"},
      {{"piv", as_input("v.csv"), "-q", "-o", d("v.h5")}, "v.csv"},
      {{"piv", as_input("v_mean.png"), "-q", "-o", d("v.h5")}, "v_mean.png"},
      {{"piv", movie.string(), "-q", "-o", d("v.h5"), "--csv", d("v.png")}, "v.png"},
      // piv --plot: the per-pair pictures OUTPUT_pair%06d.png, one of which is the input.
      {{"piv", as_input("v_pair000000.png"), "-q", "-o", d("v.h5"), "--plot"}, "v_pair%06d.png"},
      {{"symmetry", as_input("y.png"), "-q", "-o", d("y.h5")}, "y.png"},
      {{"patterns", as_input("t.png"), "-q", "-o", d("t.h5"), "--particle-diameter-px", "10"}, "t.png"},
      {{"render", as_input("r_camera.txt"), "-q", "-o", d("r.mkv")}, "r_camera.txt"},
      {{"compare", as_input("c_piv.png"), movie.string(), "-q", "-o", d("c.mkv")}, "c_piv.png"},
      {{"compare", movie.string(), as_input("c_profiles.png"), "-q", "-o", d("c.mkv")}, "c_profiles.png"},
      {{"simulate", d("r.ckpt.h5"), "-q", "-o", d("r.h5")}, "r.ckpt.h5"},
      {{"phase-diagram", d("sweep"), "-o", d("pd.png"), "--csv", d("pd.h5")}, "pd.h5"},
      {{"phase-diagram", d("sweep"), "-o", d("pd.png"), "--h5", d("pd.csv")}, "pd.csv"},
  };
  std::set<std::string> commands;
  for (const auto& c : cases) {
    commands.insert(c.args[0]);
    const auto r = test::run_cli(c.args);
    EXPECT_EQ(r.exit_code, 1) << c.args[0] << " " << c.default_name << ": " << r.output;
    EXPECT_TRUE(r.output.find("refusing to overwrite an input") != std::string::npos ||
                r.output.find("are the same file") != std::string::npos)
        << c.args[0] << " " << c.default_name << ": " << r.output;
    EXPECT_NE(r.output.find(c.default_name), std::string::npos) << r.output;
  }
  // piv-synth (no inputs; -o NAME is a prefix of NAME_a.png, NAME_b.png and
  // NAME_truth.h5): a directory in the way of NAME_truth.h5 is named before any PNG.
  fs::create_directory(dir / "x_truth.h5");
  {
    const auto r = test::run_cli({"piv-synth", "--width", "64", "--height", "64", "-o", (dir / "x").string()});
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("x_truth.h5' is a directory"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir / "x_a.png"));
    commands.insert("piv-synth");
  }
  // Every command with a default side output has a case here.
  for (const auto& s : side_outputs()) EXPECT_TRUE(commands.count(s.command)) << s.command << " has no case";
  EXPECT_FALSE(fs::exists(dir / "p.h5"));
  EXPECT_FALSE(fs::exists(dir / "r.h5"));
  // Turned off or named elsewhere, the default is not checked: these pass the guard
  // (and then fail or succeed for their own reasons, never "refusing").
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"profile", d("p_mean.csv"), "--strip-y", "10:20", "-q", "-o", d("p.h5"), "--no-pictures"},
           {"render", d("r_camera.txt"), "-q", "-o", d("r.mkv"), "--no-sidecar"},
           {"simulate", d("r.ckpt.h5"), "-q", "-o", d("r.h5"), "--checkpoint", d("other.ckpt.h5")},
           // resuming from the default checkpoint continues it in place, by design
           {"simulate", scene.string(), "-q", "-o", d("r.h5"), "--resume", d("r.ckpt.h5")}}) {
    const auto r = test::run_cli(args);
    EXPECT_EQ(r.output.find("refusing"), std::string::npos) << args[0] << ": " << r.output;
    EXPECT_EQ(r.output.find("are the same file"), std::string::npos) << args[0] << ": " << r.output;
  }
  // A default side output whose name is taken by a directory is named before any work.
  fs::create_directory(dir / "q_mean.csv");
  const auto r = test::run_cli({"profile", movie.string(), "--strip-y", "10:20", "-q", "-o", d("q.h5")});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("q_mean.csv' is a directory"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "q.h5"));
}

// Sizes x frames that clearly cannot fit are refused before any work, naming the
// options, the estimate and what is available: piv-synth renders every frame in
// memory (16384^2 px x 1000 frames x 6 bytes = 1.6 TB, more than any CI machine),
// and synth-bed's 8192^2 px x 10^6 frames stays above 3 PB even compressed 20:1.
TEST(Guard, OutputsLargerThanMemoryOrDiskAreRefusedUpFront) {
  const auto dir = test::scratch_dir();
  auto r = test::run_cli({"piv-synth", "--width", "16384", "--height", "16384", "--frames", "1000", "-o",
                          (dir / "big").string()});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("--frames 1000"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("of memory"), std::string::npos) << r.output;
  r = test::run_cli({"synth-bed", "--width", "8192", "--height", "8192", "--frames", "1000000", "-q", "-o",
                     (dir / "big.mkv").string()});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("--frames 1000000"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("free"), std::string::npos) << r.output;
  EXPECT_TRUE(test::list_dir(dir).empty()) << "something was written";
  // Ordinary sizes pass the same checks.
  r = test::run_cli({"piv-synth", "--width", "64", "--height", "64", "-o", (dir / "small").string()});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir / "small_truth.h5"));
}

TEST(Guard, SecondRunWithTheSameOutputRefusesAndKeepsTheFirstRunsPartial) {
  const auto dir = test::scratch_dir();
  const auto movie = scratch_movie(dir);
  const auto out = dir / "b.h5";
  // Hold the output as a running shakelab would (same lock, same partial name).
  core::OutputFile first(out);
  std::ofstream(first.temp_path()) << "first run's work";
  const auto r = test::run_cli({"binarize", movie.string(), "--frames", "0:3", "-q", "-o", out.string()});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("another shakelab run"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(first.temp_path()));
  first.keep_partial();
}

TEST(Guard, ExitCodesFollowTheTable) {
  EXPECT_EQ(test::run_cli({"--help"}).exit_code, 0);
  EXPECT_EQ(test::run_cli({"info", "--no-such-flag"}).exit_code, 2);                 // usage
  EXPECT_EQ(test::run_cli({}).exit_code, 2);                                          // no subcommand
  EXPECT_EQ(test::run_cli({"info", "/nonexistent/movie.mkv"}).exit_code, 1);          // input error
  EXPECT_EQ(test::run_cli({"info", "x.mkv", "--fps", "nan"}).exit_code, 1);           // refused value
  EXPECT_EQ(test::run_cli({"info", "x.mkv", "--fps", "0"}).exit_code, 1);
  EXPECT_EQ(test::run_cli({"info", "x.mkv", "--fps", "-1"}).exit_code, 1);
  EXPECT_EQ(test::run_cli({"profile", "x.mkv", "--strip-y", "1:2", "-o", "p.h5", "--fps", "0"}).exit_code, 1);
  const auto r = test::run_cli({"info", "x.mkv", "--fps", "1e400"});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_LT(r.output.size(), 400u) << r.output;
}

TEST(Info, CountSaysWhenDecodableFramesDifferAndGapsAreNamed) {
  const auto dir = test::scratch_dir();
  const auto movie = scratch_movie(dir);
  {  // a copy cut to a quarter: the container still says the full count
    std::ifstream in(movie, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(dir / "cut.mkv", std::ios::binary) << bytes.substr(0, bytes.size() / 4);
  }
  auto r = test::run_cli({"info", (dir / "cut.mkv").string(), "--count"});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("the container says"), std::string::npos) << r.output;
  r = test::run_cli({"info", movie.string(), "--count"});
  EXPECT_NE(r.output.find("(as the container says)"), std::string::npos) << r.output;
  // A numbering gap ends an image sequence with a warning naming the gap.
  r = test::run_cli({"binarize", movie.string(), "--frames", "0:6", "-q", "-o", (dir / "seq" / "f_%03d.png").string()});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  fs::remove(dir / "seq" / "f_003.png");
  r = test::run_cli({"info", (dir / "seq" / "f_%03d.png").string()});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("numbering gap"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("f_003.png' is missing"), std::string::npos) << r.output;
}

// The pictures of a short run (10 frames: a space-time diagram lower than its axis
// label) used to stop with an OpenCV ROI assertion.
TEST(Profile, TenFramesDrawTheirPictures) {
  const auto dir = test::scratch_dir();
  const auto movie = scratch_movie(dir);
  const auto r = test::run_cli({"profile", movie.string(), "--strip-y", "100:120", "--frames", "0:10", "-q", "-o",
                                (dir / "p.h5").string()});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir / "p_spacetime.png"));
}

// kill -9 in the middle of a streaming output: the .partial.h5 opens and holds the
// profiles flushed so far (SHAKELAB_FLUSH_S=0: a flush after every record, so any
// moment of the kill is after some flush).
TEST(KillNine, ProfilePartialIsReadable) {
  const auto dir = test::scratch_dir();
  const int frames = 20000;
  {
    vision::H5Writer w((dir / "long.h5").string());
    std::vector<std::uint8_t> px(static_cast<std::size_t>(frames) * 16 * 16);
    for (std::size_t i = 0; i < px.size(); ++i) px[i] = static_cast<std::uint8_t>(i * 7);
    w.write("/frames", px.data(), {static_cast<hsize_t>(frames), 16, 16});
  }
  const auto partial = dir / "p.partial.h5";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string in = (dir / "long.h5").string(), o = (dir / "p.h5").string();
    ::setenv("SHAKELAB_FLUSH_S", "0", 1);
    execl(SHAKELAB_CLI, SHAKELAB_CLI, "profile", in.c_str(), "--strip-y", "4:8", "-o", o.c_str(), "-q",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  for (int i = 0; i < 2000 && !fs::exists(partial); ++i) usleep(5000);
  usleep(300000);
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(fs::exists(partial));
  vision::H5Reader h(partial.string());
  const auto dims = h.dims("/profile/intensity");
  EXPECT_GT(dims[0], 0u) << "no profile survived the kill";
  EXPECT_EQ(dims[1], 16u);
  // The next run moves the killed run's partial aside instead of deleting it.
  const auto r = test::run_cli({"profile", (dir / "long.h5").string(), "--frames", "0:5", "--strip-y", "4:8", "-o",
                                (dir / "p.h5").string(), "-q", "--no-pictures"});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir / "p.partial.1.h5")) << r.output;
}

// kill -9 during piv: the .partial.h5 opens and every record in it is whole, and a
// rerun with the same -o works, moving the killed run's partial aside.
// SHAKELAB_FLUSH_S=0 flushes after every pair. H5Appender writes whole chunks of 16
// pairs only, each once, so the streamed datasets hold the same whole chunks after a
// flush; a kill inside a flush can leave them one chunk (16 pairs) apart, and a kill
// between a dataset's new extent and its chunk index leaves its last chunk unwritten,
// read as the fill value (NaN, frame -1). Neither may show a damaged chunk.
TEST(KillNine, PivPartialIsReadableAndARerunWorks) {
  const auto dir = test::scratch_dir();
  const int frames = 4000, side = 64;
  {  // a random dot pattern moving 2 px right per frame (periodic), as an HDF5 stack
    std::vector<std::uint8_t> base(static_cast<std::size_t>(side) * side);
    std::uint32_t x = 12345;
    for (auto& p : base) p = (x = x * 1664525u + 1013904223u) >> 24 > 200 ? 255 : 0;
    std::vector<std::uint8_t> px(static_cast<std::size_t>(frames) * side * side);
    for (int f = 0; f < frames; ++f)
      for (int r = 0; r < side; ++r)
        for (int c = 0; c < side; ++c)
          px[(static_cast<std::size_t>(f) * side + r) * side + c] = base[static_cast<std::size_t>(r) * side + (c - 2 * f % side + side) % side];
    vision::H5Writer w((dir / "long.h5").string());
    w.write("/frames", px.data(), {static_cast<hsize_t>(frames), static_cast<hsize_t>(side), static_cast<hsize_t>(side)});
  }
  const auto partial = dir / "v.partial.h5";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string in = (dir / "long.h5").string(), o = (dir / "v.h5").string();
    ::setenv("SHAKELAB_FLUSH_S", "0", 1);
    execl(SHAKELAB_CLI, SHAKELAB_CLI, "piv", in.c_str(), "-o", o.c_str(), "-q", "--no-pictures",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  for (int i = 0; i < 4000 && !fs::exists(partial); ++i) usleep(5000);
  // Kill once the partial has grown 16 KiB past its size at creation (whole chunks of the
  // seven streamed datasets written: a 16-pair chunk of a 7 x 7 field is ~2-3 KiB
  // compressed), not after a fixed delay: on a loaded machine the first pairs can take
  // longer than any fixed wait.
  std::error_code ec;
  const auto created_size = fs::file_size(partial, ec);
  for (int i = 0; i < 4000; ++i) {
    const auto now = fs::file_size(partial, ec);
    if (!ec && now > created_size + 16384) break;
    usleep(5000);
  }
  usleep(100000);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, WNOHANG), 0) << "piv finished before the kill";
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  ASSERT_TRUE(fs::exists(partial));
  {
    vision::H5Reader h(partial.string());
    const auto u = h.dims("/piv/u");
    ASSERT_EQ(u.size(), 3u);
    EXPECT_GT(u[0], 0u) << "no pair survived the kill";
    EXPECT_LT(u[0], static_cast<hsize_t>(frames - 1)) << "the kill came after the run";
    for (const char* name : {"/piv/v", "/piv/flag", "/piv/frame_a", "/piv/frame_b"}) {
      const auto d = h.dims(name);
      EXPECT_LE(std::max(d[0], u[0]) - std::min(d[0], u[0]), 16u) << name << ": more than one chunk apart";
    }
    // The pairs kept are whole: frames in order (a trailing unwritten chunk reads -1)
    // and the 2 px shift measured (PIV's sub-pixel error on a clean shift is far below
    // 0.5 px).
    auto fa = h.read<std::int64_t>("/piv/frame_a");
    std::size_t unwritten = 0;
    while (!fa.empty() && fa.back() == -1) fa.pop_back(), ++unwritten;
    EXPECT_LE(unwritten, 16u) << "more than one chunk of /piv/frame_a unwritten";
    for (std::size_t k = 1; k < fa.size(); ++k) EXPECT_GT(fa[k], fa[k - 1]);
    const auto uu = h.read<float>("/piv/u");
    const auto flag = h.read<std::uint8_t>("/piv/flag");
    std::vector<float> valid;
    for (std::size_t k = 0; k < std::min(uu.size(), flag.size()); ++k)
      if (flag[k] == 0 && std::isfinite(uu[k])) valid.push_back(uu[k]);
    ASSERT_FALSE(valid.empty());
    std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
    EXPECT_NEAR(valid[valid.size() / 2], 2.0, 0.5);
  }
  const auto r = test::run_cli({"piv", (dir / "long.h5").string(), "--frames", "0:5", "-o", (dir / "v.h5").string(),
                                "-q", "--no-pictures"});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir / "v.partial.1.h5")) << r.output;
  EXPECT_GT(vision::H5Reader((dir / "v.h5").string()).dims("/piv/u")[0], 0u);
}

// The fuzzer's libhdf5 heap overflow (tests/fuzz/known/frames_hdf5_short_deflate_chunk:
// an HDF5 stack whose frame-0 chunk inflates to 12 of 256 bytes) is refused by
// shakelab's own chunk check before libhdf5 decodes the chunk (under ASan this test
// would report the overflow otherwise).
TEST(Fuzz, ShortDeflateChunkIsRefusedBeforeLibhdf5ReadsIt) {
  const auto dir = test::scratch_dir();
  std::ifstream in(fs::path(SHAKELAB_SOURCE_DIR) / "tests/fuzz/known/frames_hdf5_short_deflate_chunk", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1u);
  std::ofstream(dir / "known.h5", std::ios::binary) << bytes.substr(1);  // byte 0 picks the extension (.h5)
  // info --count reports the frames that decode and why the others do not.
  auto r = test::run_cli({"info", (dir / "known.h5").string(), "--count"});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("holds 12 bytes, expected 256: the file is damaged"), std::string::npos) << r.output;
  // A command that needs the frames stops with the same reason.
  r = test::run_cli({"binarize", (dir / "known.h5").string(), "-q", "-o", (dir / "b.h5").string()});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("the file is damaged"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "b.h5"));
}

// The fuzzer's inputs on which libhdf5 itself crashes or asks for gigabytes
// (tests/fuzz/known/checkpoint_hdf5_*: a damaged object header that makes
// H5O__msg_iterate_real segfault or use freed memory, a damaged chunk index), given to
// every command that reads HDF5 input: each ends in shakelab's own error naming the
// file, never in a signal or a sanitizer report (the probe of hdf5_probe.hpp reads
// the headers in a child first). Under ASan the object-header input crashes libhdf5
// whenever the parent process touches it, so this test fails there without the probe.
TEST(Fuzz, DamagedHdf5FilesEndInAnErrorNamingTheFileForEveryReader) {
  const auto dir = test::scratch_dir();
  const auto scene = dir / "s.toml";
  // The scene the fuzz target resumes with (tests/fuzz/fuzz_checkpoint.cpp).
  std::ofstream(scene) << "[box]\nlength_d = 12\n[fill]\nglass_layers = 1.0\nsteel_layers = 1.0\nsettle_s = 0.005\n"
                          "[run]\nperiods = 2\n";
  int cases = 0;
  for (const char* name :
       {"checkpoint_hdf5_segv_object_header", "checkpoint_hdf5_4gb_malloc", "checkpoint_hdf5_int_read_overflow"}) {
    const fs::path input = dir / (std::string(name) + ".h5");
    fs::copy_file(fs::path(SHAKELAB_SOURCE_DIR) / "tests/fuzz/known" / name, input);
    const std::vector<std::vector<std::string>> commands{
        {"simulate", scene.string(), "-q", "--resume", input.string(), "-o", (dir / "out.h5").string()},
        {"render", input.string(), "-q", "-o", (dir / "r.mkv").string()},
        {"segregation", input.string(), "--plot", (dir / "seg.png").string()},
        {"info", input.string()},
        {"binarize", input.string(), "-q", "-o", (dir / "b.h5").string()},
        {"symmetry", input.string(), "-q", "-o", (dir / "sym.h5").string()},
    };
    for (const auto& args : commands) {
      const auto r = test::run_cli(args);
      ++cases;
      EXPECT_EQ(r.exit_code, 1) << name << " " << args[0] << ": " << r.output;  // -1: killed by a signal
      EXPECT_NE(r.output.find("shakelab: error:"), std::string::npos) << name << " " << args[0] << ": " << r.output;
      EXPECT_NE(r.output.find(input.filename().string()), std::string::npos)
          << name << " " << args[0] << ": the message does not name the file: " << r.output;
      EXPECT_EQ(r.output.find("Sanitizer"), std::string::npos) << name << " " << args[0] << ": " << r.output;
    }
    for (const char* out : {"out.h5", "r.mkv", "seg.png", "b.h5", "sym.h5"})
      EXPECT_FALSE(fs::exists(dir / out)) << out << " written from " << name;
  }
  EXPECT_EQ(cases, 18);
}

// A full disk: a 128 KiB tmpfs (we need root to mount one; skip otherwise).
class FullDisk : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::scratch_dir() / "small_fs";
    fs::create_directories(dir_);
    if (::geteuid() != 0 || ::mount("tmpfs", dir_.c_str(), "tmpfs", 0, "size=128k") != 0)
      GTEST_SKIP() << "cannot mount a small tmpfs here (needs root and mount permission); disk-full test skipped";
    mounted_ = true;
  }
  void TearDown() override {
    if (mounted_) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  fs::path dir_;
  bool mounted_ = false;
};

TEST_F(FullDisk, WritersReportNoSpaceAndCommitNothing) {
  const auto movie = scratch_movie(dir_.parent_path());
  for (const std::string name : {"b.h5", "b.mkv"}) {
    const auto r = test::run_cli({"binarize", movie.string(), "--frames", "0:200", "-q", "-o", (dir_ / name).string()});
    EXPECT_EQ(r.exit_code, 1) << name << ": " << r.output;
    EXPECT_NE(r.output.find("No space left on device"), std::string::npos) << name << ": " << r.output;
    EXPECT_FALSE(fs::exists(dir_ / name)) << name << " committed on a full disk";
  }
  const auto scene = dir_.parent_path() / "s.toml";
  std::ofstream(scene) << "[box]\nlength_d = 20\n[fill]\nglass_layers = 1\nsteel_layers = 1\nsettle_s = 0.005\n"
                          "[run]\nperiods = 3\n";
  const auto r = test::run_cli({"simulate", scene.string(), "-q", "--frames-fps", "2000", "-o", (dir_ / "r.h5").string()});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("No space left on device"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "r.h5"));
}

// binarize and compare: an output that cannot fit even at the best compression
// assumed (guard.hpp) is refused before any frame is computed, naming the sizes.
TEST_F(FullDisk, BinarizeAndCompareRefuseOutputsThatCannotFitBeforeAnyWork) {
  const auto tiny = dir_.parent_path() / "tiny_fs";
  fs::create_directories(tiny);
  if (::mount("tmpfs", tiny.c_str(), "tmpfs", 0, "size=8k") != 0) GTEST_SKIP() << "cannot mount an 8 KiB tmpfs here";
  const auto movie = scratch_movie(dir_.parent_path());  // 400 frames of 384 x 192 px: 29.5 MB raw
  const fs::path sample = fs::path(SHAKELAB_SOURCE_DIR) / "sample_data";
  struct Case {
    std::vector<std::string> args;
    std::string sizes;
  };
  // binarize: 29.5 MB / 1000 (binary frames) = 29 KB > 8 KiB; compare: wave_gas's 73
  // side-by-side frames of about 1000 x 200 px / 20 = 0.7 MB > 8 KiB.
  const std::vector<Case> cases{
      {{"binarize", movie.string(), "-q", "-o", (tiny / "b.mkv").string()}, "384 x 192 px x 400 binary frames"},
      {{"binarize", movie.string(), "-q", "-o", (tiny / "b_%05d.png").string()}, "binary frames"},
      {{"compare", (sample / "wave_gas.mkv").string(), (sample / "wave_gas.h5").string(), "-q", "-o",
        (tiny / "c.mkv").string()},
       "compare: side-by-side frames of"},
  };
  for (const auto& c : cases) {
    const auto r = test::run_cli(c.args);
    EXPECT_EQ(r.exit_code, 1) << c.args[0] << ": " << r.output;
    EXPECT_NE(r.output.find(c.sizes), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("needs at least"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("the best compression assumed"), std::string::npos) << r.output;
  }
  EXPECT_TRUE(test::list_dir(tiny).empty()) << "something was written to the full file system";
  ::umount2(tiny.c_str(), MNT_DETACH);
}

TEST_F(FullDisk, ReadOnlyFileSystemIsNamedBeforeAnyWork) {
  const auto ro = dir_.parent_path() / "ro_fs";
  fs::create_directories(ro);
  if (::mount("tmpfs", ro.c_str(), "tmpfs", MS_RDONLY, "size=64k") != 0)
    GTEST_SKIP() << "cannot mount a read-only tmpfs here";
  const auto movie = scratch_movie(dir_.parent_path());
  const auto r = test::run_cli({"binarize", movie.string(), "--frames", "0:3", "-q", "-o", (ro / "b.h5").string()});
  ::umount2(ro.c_str(), MNT_DETACH);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("Read-only file system"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace shakelab::tools
