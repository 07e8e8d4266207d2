// End-to-end tests of `shakelab sweep`, `sweep-task` and `phase-diagram` on the
// local pool: one file per task, a task killed mid-run and resumed to the same
// diagram, bad input that starts nothing.
#include <cstdlib>

#include "shakelab/sim/sweep.hpp"
#include "sweep_cli_helpers.hpp"

namespace shakelab::sim {
namespace {

TEST(SweepCli, LocalPoolWritesOneFilePerTaskAndTheDiagram) {
  const std::string& csv = reference_csv();
  const auto dir = reference_dir();
  for (int k = 0; k < 2; ++k) EXPECT_EQ(task_state(dir / "out", k), TaskState::kDone);
  EXPECT_TRUE(fs::exists(dir / "diagram.png"));
  EXPECT_TRUE(fs::exists(dir / "diagram.h5"));
  // Header + 2 tasks x 2 stations.
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5) << csv;
  EXPECT_NE(csv.find("task,seed,direction,F,gamma"), std::string::npos) << csv;
  // A rerun finds every task done and starts nothing.
  const auto r = test::run_cli({"sweep", (dir / "tiny.toml").string(), "-o", (dir / "out").string()});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("2/2 tasks done"), std::string::npos) << r.output;
  // Boundaries to overlay: NAME,GAMMA,F rows; a malformed row is an error naming the line.
  std::ofstream(dir / "lines.csv") << "name,gamma,F\nBB|gas,3.5,2.0\nBB|gas,6.0,3.0\n";
  auto d = test::run_cli({"phase-diagram", (dir / "out").string(), "-o", (dir / "o.png").string(), "--overlay",
                          (dir / "lines.csv").string()});
  EXPECT_EQ(d.exit_code, 0) << d.output;
  EXPECT_EQ(slurp(dir / "o.csv"), csv);
  std::ofstream(dir / "bad.csv") << "name,gamma,F\nBB|gas,x,2.0\n";
  d = test::run_cli({"phase-diagram", (dir / "out").string(), "-o", (dir / "b.png").string(), "--overlay",
                     (dir / "bad.csv").string()});
  EXPECT_EQ(d.exit_code, 1) << d.output;
  EXPECT_NE(d.output.find("line 2"), std::string::npos) << d.output;
  EXPECT_FALSE(fs::exists(dir / "b.png"));
  EXPECT_FALSE(fs::exists(dir / "b.csv"));
}

TEST(SweepCli, KilledLocalTaskResumesFromItsCheckpointToTheSameDiagram) {
  const auto dir = test::scratch_dir();
  const auto sweep = test::write_sweep(dir, "tiny.toml", test::kTinySweep);
  test::write_scene(dir);
  const auto out = dir / "out";
  // Prepare the directory with task 0 done, then run task 1 by hand (the command
  // both executors run) and kill it once its first station is checkpointed.
  auto r = test::run_cli({"sweep", sweep, "-o", out.string(), "-q", "--jobs", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  fs::remove(task_file(out, 1));
  const pid_t pid = start_cli({"sweep-task", out.string(), "--task", "1"}, dir / "task1.log");
  ASSERT_TRUE(wait_for(task_checkpoint(out, 1), 120)) << slurp(dir / "task1.log");
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the task finished before it was killed: " << slurp(dir / "task1.log");
  ASSERT_EQ(task_state(out, 1), TaskState::kInterrupted);
  EXPECT_EQ(read_task_result(task_checkpoint(out, 1)).stations.size(), 1u);
  r = test::run_cli({"sweep", sweep, "-o", out.string(), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = test::run_cli({"phase-diagram", out.string(), "-o", (dir / "diagram.png").string()});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(slurp(dir / "diagram.csv"), reference_csv());
}

TEST(SweepCli, FailedTaskIsRetriedAndReportedWhileTheOthersFinish) {
  const auto dir = test::scratch_dir();
  const auto sweep = test::write_sweep(dir, "tiny.toml", test::kTinySweep);
  test::write_scene(dir);
  const auto out = dir / "out";
  prepare_sweep_dir(load_sweep(sweep), out);
  // A damaged checkpoint makes task 0 fail every time it starts.
  std::ofstream(task_checkpoint(out, 0)) << "not an HDF5 file\n";
  auto r = test::run_cli({"sweep", sweep, "-o", out.string(), "--jobs", "1", "--retries", "1"});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("task 0 failed"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("retrying"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("1 of 2 tasks did not finish"), std::string::npos) << r.output;
  EXPECT_EQ(task_state(out, 0), TaskState::kFailed);
  EXPECT_EQ(task_state(out, 1), TaskState::kDone);
  // Repaired, the rerun finishes it.
  fs::remove(task_checkpoint(out, 0));
  r = test::run_cli({"sweep", sweep, "-o", out.string(), "-q"});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(task_state(out, 0), TaskState::kDone);
}

TEST(SweepCli, BadInputStartsNoTask) {
  const auto dir = test::scratch_dir();
  test::write_scene(dir);
  std::string t = test::kTinySweep;
  t.replace(t.find("key = \"F\""), 9, "key = \"fill.nope\"");
  auto r = test::run_cli({"sweep", test::write_sweep(dir, "bad.toml", t), "-o", (dir / "bad").string()});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("fill.nope"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "bad"));
  // Another sweep's directory.
  const auto good = test::write_sweep(dir, "good.toml", test::kTinySweep);
  std::string other = test::kTinySweep;
  other.replace(other.find("values = [2.0, 3.0]"), 19, "values = [2.5]");
  prepare_sweep_dir(load_sweep(test::write_sweep(dir, "other.toml", other)), dir / "taken");
  r = test::run_cli({"sweep", good, "-o", (dir / "taken").string()});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("another sweep"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::is_empty(dir / "taken" / "tasks"));
  // sbatch missing, and sbatch refusing the array.
  const std::string path = std::getenv("PATH");
  fs::create_directories(dir / "nobin");
  ::setenv("PATH", (dir / "nobin").c_str(), 1);
  r = test::run_cli({"sweep", good, "-o", (dir / "s1").string(), "--executor", "slurm"});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("'sbatch' is not on PATH"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "s1"));
  fs::create_directories(dir / "fakebin");
  std::ofstream(dir / "fakebin" / "sbatch") << "#!/bin/sh\necho 'sbatch: error: Batch job submission failed: Invalid account'\nexit 1\n";
  fs::permissions(dir / "fakebin" / "sbatch", fs::perms::owner_all);
  ::setenv("PATH", (dir / "fakebin").c_str(), 1);
  r = test::run_cli({"sweep", good, "-o", (dir / "s2").string(), "--executor", "slurm", "--account", "nobody"});
  ::setenv("PATH", path.c_str(), 1);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("Invalid account"), std::string::npos) << r.output;
  for (int k = 0; k < 2; ++k) EXPECT_EQ(task_state(dir / "s2", k), TaskState::kPending);
}

}  // namespace
}  // namespace shakelab::sim
