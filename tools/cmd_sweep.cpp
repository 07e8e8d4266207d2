// shakelab sweep SWEEP.toml -o DIR: the tasks of a parameter sweep (libsim sweep.hpp)
// run by a local pool of processes or a SLURM job array; both run the same command,
// `shakelab sweep-task DIR --task K`, which can also be run by hand.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "common.hpp"
#include "shakelab/sim/sweep.hpp"
#include "shakelab/tools/interrupt.hpp"
#include "shakelab/vision/error.hpp"

extern char** environ;

namespace shakelab::tools {
namespace {
namespace fs = std::filesystem;

struct SweepOpts {
  std::string sweep, dir, executor = "local";
  int jobs = 0, retries = 1;
  double poll_s = 5;
  std::string time, mem, partition, account;
  std::vector<std::string> sbatch_args;
  bool no_wait = false, quiet = false;
};

fs::path self_exe() { return fs::read_symlink("/proc/self/exe"); }

// A program on PATH (empty if none).
std::string on_path(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::stringstream s(path ? path : "");
  for (std::string d; std::getline(s, d, ':');)
    if (!d.empty() && ::access((fs::path(d) / name).c_str(), X_OK) == 0) return (fs::path(d) / name).string();
  return "";
}

// Runs a command line through the shell, returning its exit status and output.
int capture(const std::string& cmd, std::string& out) {
  out.clear();
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
  const int st = ::pclose(p);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}

std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string failure_of(const fs::path& dir, int task) {
  std::ifstream f(sim::task_failed_file(dir, task));
  std::string line;
  std::getline(f, line);
  return line.empty() ? "no message (see " + (dir / "tasks").string() + "/task_*.log)" : line;
}

struct Tally {
  int done = 0, failed = 0, other = 0;
  double cpu_s = 0;
};
Tally tally(const fs::path& dir, int n) {
  Tally t;
  for (int k = 0; k < n; ++k) {
    const auto s = sim::task_state(dir, k);
    s == sim::TaskState::kDone ? ++t.done : s == sim::TaskState::kFailed ? ++t.failed : ++t.other;
    const fs::path f = s == sim::TaskState::kDone ? sim::task_file(dir, k) : sim::task_checkpoint(dir, k);
    if (s == sim::TaskState::kDone || s == sim::TaskState::kInterrupted) try {
        for (const auto& st : sim::read_task_result(f).stations) t.cpu_s += st.cpu_s;
      } catch (const Error&) {
      }
  }
  return t;
}

void progress_line(const fs::path& dir, int n, int running, int done0, std::chrono::steady_clock::time_point t0) {
  const Tally t = tally(dir, n);
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int new_done = t.done - done0, left = n - t.done - t.failed;
  char eta[64] = "?";
  if (new_done > 0) std::snprintf(eta, sizeof eta, "%.1f min", el / new_done * left / 60);
  std::fprintf(stderr, "sweep: %d/%d tasks done, %d running, %d failed; CPU %.3f h; time left ~%s\n", t.done, n,
               running, t.failed, t.cpu_s / 3600, eta);
}

pid_t spawn_task(const fs::path& dir, int k) {
  const std::string exe = self_exe().string(), d = fs::absolute(dir).string(), ks = std::to_string(k);
  char log[64];
  std::snprintf(log, sizeof log, "task_%04d.log", k);
  const std::string log_path = (dir / "tasks" / log).string();
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  std::vector<std::string> args{exe, "sweep-task", d, "--task", ks};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, exe.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw Error("cannot start '" + exe + " sweep-task': " + std::strerror(rc));
  return pid;
}

// A local pool: at most `jobs` tasks at once; a failed task is retried (it resumes
// from its checkpoint) up to `retries` times while the others go on.
void run_local(const SweepOpts& o, const fs::path& dir, int n) {
  const int jobs = o.jobs > 0 ? o.jobs : std::max(1u, std::thread::hardware_concurrency());
  std::deque<int> queue;
  for (int k = 0; k < n; ++k)
    if (sim::task_state(dir, k) != sim::TaskState::kDone) queue.push_back(k);
  std::map<pid_t, int> running;
  std::map<int, int> attempts;
  const auto t0 = std::chrono::steady_clock::now();
  const int done0 = n - static_cast<int>(queue.size());
  bool forwarded = false;
  bool report = !o.quiet;
  while (!queue.empty() || !running.empty()) {
    while (static_cast<int>(running.size()) < jobs && !queue.empty() && !interrupt_requested()) {
      const int k = queue.front();
      queue.pop_front();
      running[spawn_task(dir, k)] = k;
    }
    if (report) progress_line(dir, n, static_cast<int>(running.size()), done0, t0);
    report = false;
    int status = 0;
    pid_t pid = 0;
    // Polled, so that an interrupt (SIGINT/SIGTERM) reaches the tasks: they stop
    // after their current period and keep their checkpoints.
    while ((pid = ::waitpid(-1, &status, WNOHANG)) == 0) {
      if (interrupt_requested() && !forwarded) {
        for (const auto& [p, task] : running) ::kill(p, SIGTERM);
        forwarded = true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (pid < 0) break;
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const int k = it->second;
    running.erase(it);
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0 && sim::task_state(dir, k) == sim::TaskState::kDone;
    if (!ok && !interrupt_requested()) {
      const std::string why = WIFSIGNALED(status) ? "killed by signal " + std::to_string(WTERMSIG(status))
                                                  : failure_of(dir, k);
      std::fprintf(stderr, "sweep: task %d failed (%s)%s\n", k, why.c_str(),
                   ++attempts[k] <= o.retries ? "; retrying from its checkpoint" : "");
      if (attempts[k] <= o.retries) queue.push_back(k);
    }
    report = !o.quiet;
  }
  if (!o.quiet) progress_line(dir, n, 0, done0, t0);
}

std::string sbatch_command(const SweepOpts& o, const fs::path& dir, const std::string& sbatch,
                           const std::vector<int>& tasks, const std::string& name) {
  const fs::path script = dir / "slurm" / "task.sh";
  fs::create_directories(dir / "slurm");
  {
    std::ofstream s(script);
    s << "#!/bin/sh\n# One task of the sweep; the same command runs a task by hand.\nexec " << quote(self_exe().string())
      << " sweep-task " << quote(fs::absolute(dir).string()) << " --task \"$SLURM_ARRAY_TASK_ID\"\n";
  }
  fs::permissions(script, fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read);
  std::string array;
  for (int k : tasks) array += (array.empty() ? "" : ",") + std::to_string(k);
  std::string cmd = quote(sbatch) + " --parsable --job-name=" + quote("shakelab-" + name) + " --array=" + array +
                    " --cpus-per-task=1 --output=" + quote(fs::absolute(dir / "slurm").string() + "/task_%a.log");
  if (!o.time.empty()) cmd += " --time=" + quote(o.time);
  if (!o.mem.empty()) cmd += " --mem=" + quote(o.mem);
  if (!o.partition.empty()) cmd += " --partition=" + quote(o.partition);
  if (!o.account.empty()) cmd += " --account=" + quote(o.account);
  for (const auto& a : o.sbatch_args) cmd += " " + quote(a);
  return cmd + " " + quote(fs::absolute(script).string());
}

// One job array through sbatch; then (unless --no-wait) squeue until the array
// has left the queue, task states read from the files, failed tasks resubmitted.
void run_slurm(const SweepOpts& o, const fs::path& dir, int n, const std::string& sbatch, const std::string& name) {
  const auto t0 = std::chrono::steady_clock::now();
  int done0 = tally(dir, n).done;
  for (int round = 0; round <= o.retries; ++round) {
    std::vector<int> todo;
    for (int k = 0; k < n; ++k)
      if (sim::task_state(dir, k) != sim::TaskState::kDone) todo.push_back(k);
    if (todo.empty()) return;
    std::string out;
    if (capture(sbatch_command(o, dir, sbatch, todo, name), out) != 0)
      throw Error("--executor slurm: sbatch refused the job array: " + out);
    const std::string job = out.substr(0, out.find_first_of(";\n"));
    std::fprintf(stderr, "sweep: submitted %zu tasks as SLURM job array %s\n", todo.size(), job.c_str());
    if (o.no_wait) return;
    for (;;) {
      std::this_thread::sleep_for(std::chrono::duration<double>(o.poll_s));
      throw_if_interrupted();
      std::string q;
      const int rc = capture("squeue -h -j " + job + " -o %T", q);
      int queued = 0, running = 0;
      std::stringstream ss(q);
      for (std::string l; std::getline(ss, l);)
        if (!l.empty()) l == "RUNNING" ? ++running : ++queued;
      if (!o.quiet) {
        progress_line(dir, n, running, done0, t0);
        if (queued) std::fprintf(stderr, "sweep: %d array tasks waiting in the SLURM queue\n", queued);
      }
      if (rc != 0 || queued + running == 0) break;
    }
    std::string acct;
    if (capture("sacct -n -X -j " + job + " -o JobID,State,ExitCode", acct) == 0 && !acct.empty() && !o.quiet)
      std::fprintf(stderr, "sweep: sacct:\n%s", acct.c_str());
    for (int k : todo)
      if (sim::task_state(dir, k) != sim::TaskState::kDone)
        std::fprintf(stderr, "sweep: task %d not finished (%s)%s\n", k, failure_of(dir, k).c_str(),
                     round < o.retries ? "; resubmitting" : "");
  }
}

void run_sweep(const SweepOpts& o) {
  const sim::SweepSpec spec = sim::load_sweep(o.sweep);
  const auto tasks = sim::expand_sweep(spec);
  std::string sbatch;
  if (o.executor == "slurm") {
    sbatch = on_path("sbatch");
    if (sbatch.empty())
      throw Error("--executor slurm: 'sbatch' is not on PATH (is this a SLURM login node? scripts/slurm-local.sh "
                  "starts a one-node cluster); no task was started");
  } else if (o.executor != "local") {
    throw Error("--executor '" + o.executor + "': expected 'local' or 'slurm'");
  }
  const fs::path dir(o.dir);
  sim::prepare_sweep_dir(spec, dir);
  std::fprintf(stderr, "sweep: '%s' (id %s): %zu tasks x %zu stations -> %s\n", spec.name.c_str(), spec.id.c_str(),
               tasks.size(), tasks.front().stations.size(), dir.c_str());
  const int n = static_cast<int>(tasks.size());
  if (o.executor == "slurm") run_slurm(o, dir, n, sbatch, spec.name);
  else run_local(o, dir, n);
  throw_if_interrupted();
  if (o.no_wait) return;
  const Tally t = tally(dir, n);
  std::fprintf(stderr, "sweep: %d/%d tasks done, %d failed, CPU %.3f h; merge with: shakelab phase-diagram %s -o diagram.png\n",
               t.done, n, n - t.done, t.cpu_s / 3600, dir.c_str());
  if (t.done < n) throw Error("sweep '" + o.sweep + "': " + std::to_string(n - t.done) + " of " + std::to_string(n) +
                              " tasks did not finish (rerun the same command to resume them)");
}

struct TaskOpts {
  std::string dir;
  int task = -1;
};

void run_sweep_task_cmd(const TaskOpts& o) {
  int k = o.task;
  if (k < 0) {
    const char* id = std::getenv("SLURM_ARRAY_TASK_ID");
    if (!id) throw Error("--task is required (or SLURM_ARRAY_TASK_ID in a job array)");
    k = std::atoi(id);
  }
  const fs::path dir(o.dir);
  try {
    sim::TaskCallbacks cb;
    cb.stop = [] { return interrupt_requested(); };
    cb.station = [k](const sim::StationResult& s, int i, int n) {
      std::fprintf(stderr, "sweep-task %d: station %d/%d Gamma = %g: %s, %.1f s CPU\n", k, i + 1, n, s.gamma,
                   s.name.c_str(), s.cpu_s);
    };
    if (!sim::run_sweep_task(dir, k, cb)) throw Interrupted();
  } catch (const Interrupted&) {
    throw;  // not a failure: the checkpoint of the last station is kept
  } catch (const Error& e) {
    if (fs::exists(dir / "tasks")) std::ofstream(sim::task_failed_file(dir, k)) << e.what() << "\n";
    throw;
  }
}

}  // namespace

void add_sweep_command(CLI::App& app) {
  auto o = std::make_shared<SweepOpts>();
  auto* cmd = app.add_subcommand("sweep",
                                 "Parameter sweep of simulations (docs/sweeps.md): one task per grid point, seed and "
                                 "direction, each holding at the Gamma stations; resumable");
  cmd->add_option("sweep", o->sweep, "Sweep description (TOML)")->required()->check(CLI::ExistingFile);
  cmd->add_option("-o,--output", o->dir, "Sweep directory (tasks/task_NNNN.h5)")->required();
  cmd->add_option("--executor", o->executor, "local (a pool of processes) or slurm (one sbatch job array)")
      ->capture_default_str();
  cmd->add_option("--jobs", o->jobs, "Local: tasks at once (default: one per core)")->check(CLI::PositiveNumber);
  cmd->add_option("--retries", o->retries, "Retries of a failed task (it resumes from its checkpoint)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_option("--time", o->time, "SLURM: --time per task (e.g. 02:00:00)");
  cmd->add_option("--mem", o->mem, "SLURM: --mem per task (e.g. 2G)");
  cmd->add_option("--partition", o->partition, "SLURM: --partition");
  cmd->add_option("--account", o->account, "SLURM: --account");
  cmd->add_option("--sbatch-arg", o->sbatch_args, "SLURM: one more sbatch argument (repeatable)");
  cmd->add_option("--poll-s", o->poll_s, "SLURM: seconds between squeue polls")->capture_default_str();
  cmd->add_flag("--no-wait", o->no_wait, "SLURM: submit and return (rerun later to resume or merge)");
  cmd->add_flag("-q,--quiet", o->quiet, "No progress lines");
  cmd->callback([o] { run_sweep(*o); });

  auto t = std::make_shared<TaskOpts>();
  auto* tc = app.add_subcommand("sweep-task", "One task of a prepared sweep directory (what both executors run)");
  tc->add_option("dir", t->dir, "Sweep directory")->required();
  tc->add_option("--task", t->task, "Task index (default: $SLURM_ARRAY_TASK_ID)")->check(CLI::NonNegativeNumber);
  tc->callback([t] { run_sweep_task_cmd(*t); });
}

}  // namespace shakelab::tools
