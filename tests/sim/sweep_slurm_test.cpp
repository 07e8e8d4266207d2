// The tiny sweep through a one-node SLURM cluster (scripts/slurm-local.sh, started
// and stopped here): the same merged diagram as the local pool, also after an
// array task is killed mid-run and the sweep rerun. Skips where the cluster cannot
// start, unless SHAKELAB_REQUIRE_SLURM is set (CI).
#include <cstdlib>

#include "shakelab/sim/sweep.hpp"
#include "sweep_cli_helpers.hpp"

namespace shakelab::sim {
namespace {

// The one-node cluster, started once for the SLURM tests and stopped after them.
class SlurmSweep : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    state_ = (test::scratch_dir() / "slurm").string();
    const std::string cmd = std::string(SHAKELAB_SOURCE_DIR) + "/scripts/slurm-local.sh start " + state_ + " 2>&1";
    FILE* p = ::popen(cmd.c_str(), "r");
    char buf[512];
    while (std::fgets(buf, sizeof buf, p)) why_ += buf;
    up_ = ::pclose(p) == 0;
    if (up_) ::setenv("SLURM_CONF", (state_ + "/slurm.conf").c_str(), 1);
  }
  static void TearDownTestSuite() {
    if (!state_.empty())
      std::system((std::string(SHAKELAB_SOURCE_DIR) + "/scripts/slurm-local.sh stop " + state_ + " >/dev/null 2>&1").c_str());
  }
  void SetUp() override {
    if (up_) return;
    // CI sets SHAKELAB_REQUIRE_SLURM=1: there a cluster that cannot start is a failure.
    if (std::getenv("SHAKELAB_REQUIRE_SLURM")) FAIL() << "SLURM cluster did not start: " << why_;
    GTEST_SKIP() << "SLURM cluster cannot start here (scripts/slurm-local.sh): " << why_;
  }
  static inline std::string state_, why_;
  static inline bool up_ = false;
};

TEST_F(SlurmSweep, JobArrayGivesTheSameDiagramAsTheLocalPool) {
  const auto dir = test::scratch_dir();
  const auto sweep = test::write_sweep(dir, "tiny.toml", test::kTinySweep);
  test::write_scene(dir);
  auto r = test::run_cli({"sweep", sweep, "-o", (dir / "out").string(), "--executor", "slurm", "--poll-s", "0.5",
                          "--time", "00:10:00", "--mem", "500M"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("SLURM job array"), std::string::npos) << r.output;
  r = test::run_cli({"phase-diagram", (dir / "out").string(), "-o", (dir / "diagram.png").string()});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(slurp(dir / "diagram.csv"), reference_csv());
}

TEST_F(SlurmSweep, CancelledArrayTaskResumesToTheSameDiagram) {
  // scancel races the task's last station (a fraction of a second in the tiny sweep):
  // on a loaded machine the task may finish before the kill lands. That attempt tests
  // nothing, so it is repeated in a fresh directory (at most 3 attempts).
  std::filesystem::path dir, out, sweep;
  bool killed = false;
  for (int attempt = 0; attempt < 3 && !killed; ++attempt) {
    dir = test::scratch_dir();
    sweep = test::write_sweep(dir, "tiny.toml", test::kTinySweep);
    test::write_scene(dir);
    out = dir / "out";
    auto r = test::run_cli({"sweep", sweep.string(), "-o", out.string(), "--executor", "slurm", "--no-wait"});
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const auto p = r.output.find("job array ");
    ASSERT_NE(p, std::string::npos) << r.output;
    const std::string job = r.output.substr(p + 10, r.output.find_first_of(" \n", p + 10) - p - 10);
    // Kill array task 1 (SIGKILL, as a node failure would) after its first station.
    ASSERT_TRUE(wait_for(task_checkpoint(out, 1), 120));
    const auto kr = std::system(("scancel --signal=KILL " + job + "_1").c_str());
    EXPECT_EQ(kr, 0);
    for (int i = 0; i < 600 && std::system(("squeue -h -j " + job + " | grep -q .").c_str()) == 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    killed = task_state(out, 1) != TaskState::kDone;
    if (!killed) std::printf("attempt %d: task 1 finished before the kill landed; again\n", attempt + 1);
  }
  ASSERT_TRUE(killed) << "task 1 finished before it was killed, 3 times";
  auto r = test::run_cli({"sweep", sweep.string(), "-o", out.string(), "--executor", "slurm", "--poll-s", "0.5"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = test::run_cli({"phase-diagram", out.string(), "-o", (dir / "diagram.png").string()});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(slurp(dir / "diagram.csv"), reference_csv());
}

}  // namespace
}  // namespace shakelab::sim
