// Table-driven over the option definitions themselves (issue 15): every numeric
// option of every subcommand, as registered with CLI11 in build_app, refuses inf,
// nan and absurd magnitudes with a short message naming the option, before any
// command runs. A new option cannot be forgotten: the table is the app.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <ctime>
#include <cmath>
#include <regex>
#include <thread>

#include "app.hpp"
#include "cli_names.hpp"
#include "guard.hpp"
#include "shakelab/vision/error.hpp"
#include "test_support.hpp"

namespace shakelab::tools {
namespace {

struct Stop {};  // thrown after parsing: no command runs in these tests

bool numeric(const CLI::Option* o) {
  const std::string t = o->get_type_name();
  return o->get_expected_min() > 0 &&
         (t.find("FLOAT") != std::string::npos || t.find("INT") != std::string::npos ||
          t.find("NUMBER") != std::string::npos);
}

struct Target {
  std::string command, flag;
};

std::vector<Target> numeric_options() {
  CLI::App app;
  AppFlags flags;
  build_app(app, flags);
  std::vector<Target> out;
  const auto walk = [&](CLI::App* a, const std::string& cmd, auto& self) -> void {
    for (CLI::Option* o : a->get_options([](const CLI::Option*) { return true; }))
      if (numeric(o) && o->nonpositional()) out.push_back({cmd, o->get_name()});
    for (CLI::App* g : a->get_subcommands([](CLI::App* s) { return s->get_name().empty(); })) self(g, cmd, self);
  };
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) walk(sub, sub->get_name(), walk);
  return out;
}

TEST(OptionTable, EveryNumericOptionRefusesNonFiniteAndHugeValues) {
  const auto targets = numeric_options();
  // shakelab has well over 100 numeric options; a much smaller count means the
  // walk above lost the subcommands or option groups.
  ASSERT_GT(targets.size(), 100u);
  const std::regex long_number("[0-9]{20,}");
  int checked = 0;
  for (const auto& t : targets) {
    for (const std::string value : {"inf", "-inf", "nan", "1e300", "-1e300", "1e16"}) {
      CLI::App app;
      AppFlags flags;
      build_app(app, flags);
      bool ran = false;
      // Stop before any command runs, whatever happens in parsing.
      app.parse_complete_callback([&ran] {
        ran = true;
        throw Stop{};
      });
      std::vector<std::string> args{value, t.flag, t.command};  // CLI11 takes them in reverse
      std::string message;
      try {
        app.parse(args);
      } catch (const CLI::ParseError& e) {
        message = e.what();
      } catch (const Stop&) {
      }
      EXPECT_FALSE(ran) << t.command << " " << t.flag << " " << value << " was accepted";
      EXPECT_NE(message.find(t.flag), std::string::npos) << t.command << " " << t.flag << " " << value << ": " << message;
      EXPECT_LT(message.size(), 300u) << message;
      EXPECT_FALSE(std::regex_search(message, long_number)) << message;
      ++checked;
    }
  }
  EXPECT_EQ(checked, static_cast<int>(targets.size()) * 6);
}

// 0 and -1 for every numeric option (issue 15). Each value is parsed first: refused
// there, the message names the option. Accepted by the option's definition, the
// command then runs for real, in a child process on a small input (the base
// arguments below), and must end within a time limit with exit 0, or exit 1 naming
// the option: never a signal, an internal error or a hang. The options come from
// build_app, so a new option is tried without anyone adding it here; a new command
// fails the test until it has base arguments.
namespace fs = std::filesystem;

struct Outcome {
  bool parsed_refused = false;
  std::string message;
  int status = 0;  // the child's wait status when it ran
  double seconds = 0;
};

// Runs `args` (argv order, command first) as shakelab's main would, in a child.
Outcome run_in_child(const std::vector<std::string>& args, const fs::path& log, int limit_s) {
  Outcome out;
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    std::FILE* f = std::freopen(log.c_str(), "w", stderr);
    if (!f) _exit(120);
    dup2(fileno(stderr), 1);
    alarm(static_cast<unsigned>(limit_s));  // a hang ends in SIGALRM
    CLI::App app;
    AppFlags flags;
    build_app(app, flags);
    std::vector<std::string> rev(args.rbegin(), args.rend());
    int code = 0;
    try {
      app.parse(rev);
    } catch (const CLI::ParseError& e) {
      std::fprintf(stderr, "%s\n", e.what());
      code = e.get_exit_code() == 0 ? 0 : (dynamic_cast<const CLI::ValidationError*>(&e) ||
                                                   dynamic_cast<const CLI::ConversionError*>(&e)
                                               ? 1
                                               : 2);
    } catch (const Interrupted&) {
      code = 130;
    } catch (const Error& e) {
      std::fprintf(stderr, "error: %s\n", to_cli_terms(e.what()).c_str());
      code = 1;
    } catch (const std::bad_alloc&) {
      std::fprintf(stderr, "error: out of memory\n");
      code = 1;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "internal error: %s\n", e.what());
      code = 3;
    }
    std::fflush(nullptr);
    _exit(code);
  }
  waitpid(pid, &out.status, 0);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::ifstream in(log);
  out.message.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return out;
}

// A run of the small inputs below takes well under a second; 30 s means it hangs
// (or does far more work than the value asks for).
constexpr int kLimitS = 30;

TEST(OptionTable, ZeroAndMinusOneAreRefusedNamingTheOptionOrRunCleanly) {
  const auto dir = test::scratch_dir();
  const fs::path src = SHAKELAB_SOURCE_DIR;
  const std::string movie = (dir / "movie.mkv").string();
  fs::copy_file(src / "sample_data" / "synthetic_bed.mkv", movie);
  const std::string sim = (src / "sample_data" / "leidenfrost.h5").string();
  const std::string scene = (dir / "s.toml").string();
  std::ofstream(scene) << "[box]\nlength_d = 10\n[fill]\nglass_layers = 0.5\nsteel_layers = 0.5\nsettle_s = 0.002\n"
                          "[run]\nperiods = 1\n";
  // A PIV field and its truth for piv-eval.
  auto made = test::run_cli({"piv-synth", "--width", "64", "--height", "64", "-o", (dir / "syn").string()});
  ASSERT_EQ(made.exit_code, 0) << made.output;
  made = test::run_cli({"piv", (dir / "syn_a.png").string(), (dir / "syn_b.png").string(), "-q", "--no-pictures", "-o",
                        (dir / "syn.h5").string()});
  ASSERT_EQ(made.exit_code, 0) << made.output;
  // A simulation with its series, for segregation.
  made = test::run_cli({"simulate", scene, "-q", "-o", (dir / "sim.h5").string()});
  ASSERT_EQ(made.exit_code, 0) << made.output;
  const auto o = [&](const std::string& name) { return (dir / "out" / name).string(); };
  // Small, quick runs of every command (their outputs under dir/out, removed after
  // each run). sweep / sweep-task run whole simulations per task and phase-diagram
  // needs a finished sweep: their numeric options are checked at the parse only.
  const std::map<std::string, std::vector<std::string>> base{
      {"info", {movie}},
      {"base", {movie, "--frames", "0:4", "-q", "-o", o("base.h5")}},
      {"binarize", {movie, "--frames", "0:3", "-q", "-o", o("b.h5")}},
      {"profile", {movie, "--frames", "0:4", "--strip-y", "100:120", "--no-pictures", "-q", "-o", o("p.h5")}},
      {"synth-bed", {"--frames", "3", "--width", "64", "--height", "128", "--base-row", "100", "--amplitude-px", "5", "-q",
                     "-o", o("s.h5")}},
      {"symmetry", {movie, "--frames", "0:16", "--no-pictures", "-q", "-o", o("y.h5")}},
      {"patterns", {movie, "--frames", "0:16", "--particle-diameter-px", "10", "--shake-hz", "27.3", "--no-pictures", "-q",
                    "-o", o("t.h5")}},
      {"piv", {movie, "--frames", "0:3", "--no-pictures", "-q", "-o", o("v.h5")}},
      {"piv-synth", {"--width", "64", "--height", "64", "-o", o("ps")}},
      {"piv-eval", {(dir / "syn.h5").string(), (dir / "syn_truth.h5").string()}},
      {"simulate", {scene, "-q", "-o", o("r.h5")}},
      {"segregation", {(dir / "sim.h5").string()}},
      {"render", {sim, "--frames", "0:2", "-q", "--no-sidecar", "-o", o("r.h5")}},
      {"compare", {movie, sim, "--frames", "0:2", "--no-pictures", "-q", "-o", o("c.h5")}},
  };
  const std::set<std::string> parse_only{"sweep", "sweep-task", "phase-diagram"};
  // The base runs themselves succeed (else every failure below would be theirs).
  const char* only = std::getenv("SHAKELAB_OPTIONS_COMMAND");  // one command, for a rerun
  for (const auto& [cmd, args] : base) {
    if (only && *only && cmd != only) continue;
    fs::create_directories(dir / "out");
    std::vector<std::string> argv{cmd};
    argv.insert(argv.end(), args.begin(), args.end());
    const Outcome r = run_in_child(argv, dir / "log.txt", kLimitS);
    fs::remove_all(dir / "out");
    ASSERT_TRUE(WIFEXITED(r.status) && WEXITSTATUS(r.status) == 0) << cmd << " base run failed:\n" << r.message;
  }
  const auto targets = numeric_options();
  ASSERT_GT(targets.size(), 100u);
  // Runs cost ~0.3 s each and there are ~500 (option, value) pairs that the parse
  // accepts: every 4th runs (every 16th under the sanitizers, SHAKELAB_TEST_SCALE
  // < 1), a different share each day, to stay within the CI time; the parse-level
  // check covers all. SHAKELAB_OPTIONS_STRIDE=1 runs every pair (about 3 min),
  // SHAKELAB_OPTIONS_OFFSET picks the share (the value used is printed).
  const auto env_int = [](const char* name, int fallback) {
    const char* e = std::getenv(name);
    return e && *e ? std::max(0, std::atoi(e)) : fallback;
  };
  const int stride = std::max(1, env_int("SHAKELAB_OPTIONS_STRIDE", test::test_scale() < 1 ? 16 : 4));
  const int offset = env_int("SHAKELAB_OPTIONS_OFFSET", static_cast<int>(std::time(nullptr) / 86400)) % stride;
  std::printf("0/-1 runs: every %d-th of %zu options x 2, SHAKELAB_OPTIONS_OFFSET=%d\n", stride, targets.size(), offset);
  std::fflush(stdout);
  int runs = 0, refused_at_parse = 0, k = 0;
  std::vector<std::string> problems;
  for (const auto& t : targets) {
    for (const std::string value : {"0", "-1"}) {
      // Parse only (no command runs).
      CLI::App app;
      AppFlags flags;
      build_app(app, flags);
      app.parse_complete_callback([] { throw Stop{}; });
      std::vector<std::string> args{value, t.flag, t.command};
      std::string message;
      bool refused = false;
      try {
        app.parse(args);
      } catch (const CLI::ParseError& e) {
        message = e.what();
        refused = !dynamic_cast<const CLI::RequiredError*>(&e);
      } catch (const Stop&) {
      }
      if (refused) {
        ++refused_at_parse;
        if (message.find(t.flag) == std::string::npos && message.find(t.command) == std::string::npos)
          problems.push_back(t.command + " " + t.flag + " " + value + ": refused without naming it: " + message);
        continue;
      }
      if (parse_only.count(t.command) || (only && *only && t.command != only)) continue;
      if (k++ % stride != offset) continue;
      const auto b = base.find(t.command);
      if (b == base.end()) {
        problems.push_back(t.command + ": no base arguments in this test (a new command?)");
        continue;
      }
      fs::create_directories(dir / "out");
      std::vector<std::string> argv{t.command};
      argv.insert(argv.end(), b->second.begin(), b->second.end());
      // The option given twice (base and here) would be a usage error: put ours last
      // and let it replace a base value of the same option.
      for (std::size_t i = 1; i + 1 < argv.size(); ++i)
        if (argv[i] == t.flag) argv.erase(argv.begin() + static_cast<long>(i), argv.begin() + static_cast<long>(i) + 2);
      argv.push_back(t.flag);
      argv.push_back(value);
      const Outcome r = run_in_child(argv, dir / "log.txt", kLimitS);
      fs::remove_all(dir / "out");
      ++runs;
      const std::string what = t.command + " " + t.flag + " " + value;
      if (r.seconds > 2) std::printf("slow: %s took %.1f s\n", what.c_str(), r.seconds), std::fflush(stdout);
      if (WIFSIGNALED(r.status)) {
        problems.push_back(what + ": killed by signal " + std::to_string(WTERMSIG(r.status)) +
                           (WTERMSIG(r.status) == SIGALRM ? " (hang: over " + std::to_string(kLimitS) + " s)" : std::string()) + "\n" + r.message);
        continue;
      }
      const int code = WEXITSTATUS(r.status);
      if (code == 0) continue;
      if (code != 1)
        problems.push_back(what + ": exit " + std::to_string(code) + "\n" + r.message);
      else if (r.message.find(t.flag) == std::string::npos)
        problems.push_back(what + ": exit 1 without naming " + t.flag + ":\n" + r.message);
    }
  }
  std::printf("%d refused at the parse, %d runs\n", refused_at_parse, runs);
  EXPECT_GT(refused_at_parse + runs, 0);
  for (const auto& p : problems) ADD_FAILURE() << p;
}

TEST(OptionTable, OrdinaryValuesPassTheGenericGuard) {
  // The guard must not refuse sensible numbers (per-option rules live in validate()).
  for (const std::string value : {"0", "-1", "2.5", "1e6", "12345678"}) {
    CLI::App app;
    AppFlags flags;
    build_app(app, flags);
    bool ran = false;
    app.parse_complete_callback([&ran] {
      ran = true;
      throw Stop{};
    });
    std::vector<std::string> args{value, "--u", "x", "-o", "piv-synth"};  // --u: a displacement of either sign
    try {
      app.parse(args);
    } catch (const CLI::ParseError& e) {
      ADD_FAILURE() << value << ": " << e.what();
    } catch (const Stop&) {
    }
    EXPECT_TRUE(ran) << value;
  }
}

}  // namespace
}  // namespace shakelab::tools
