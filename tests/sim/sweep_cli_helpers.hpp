#pragma once
// Helpers of the sweep end-to-end tests: the tiny sweep's reference run on the
// local pool, a child process to kill, waiting for a file.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "sweep_fixtures.hpp"
#include "test_support.hpp"

namespace shakelab::sim {
namespace fs = std::filesystem;

inline std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// One per process (ctest runs each test in its own process, possibly in parallel).
inline fs::path reference_dir() {
  return fs::path(SHAKELAB_TEST_TMP_DIR) / ("sweep_reference_" + std::to_string(::getpid()));
}

// Runs the tiny sweep locally once per test binary: the reference of the other tests.
inline const std::string& reference_csv() {
  static const std::string csv = [] {
    const auto dir = reference_dir();
    fs::remove_all(dir);
    fs::create_directories(dir);
    const auto sweep = test::write_sweep(dir, "tiny.toml", test::kTinySweep);
    test::write_scene(dir);
    auto r = test::run_cli({"sweep", sweep, "-o", (dir / "out").string(), "--executor", "local", "--jobs", "2", "-q"});
    EXPECT_EQ(r.exit_code, 0) << r.output;
    r = test::run_cli({"phase-diagram", (dir / "out").string(), "-o", (dir / "diagram.png").string()});
    EXPECT_EQ(r.exit_code, 0) << r.output;
    return slurp(dir / "diagram.csv");
  }();
  return csv;
}

// A child process running the shakelab binary (for killing it mid-run).
inline pid_t start_cli(const std::vector<std::string>& args, const fs::path& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<std::string> a{SHAKELAB_CLI};
    a.insert(a.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& s : a) argv.push_back(s.data());
    argv.push_back(nullptr);
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

// Waits up to `seconds` for a file to appear.
inline bool wait_for(const fs::path& p, double seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(p)) {
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > seconds) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

}  // namespace shakelab::sim
