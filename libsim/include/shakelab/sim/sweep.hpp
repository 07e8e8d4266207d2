#pragma once
// Parameter sweeps of simulations (issue 12, docs/sweeps.md): a TOML sweep
// description (a base scene, axes over scene keys, a protocol of Gamma stations,
// seeds) expanded into tasks; one task = one simulation that holds at each Gamma
// station in turn (an up- or down-sweep at a fixed point of the axes, or one fixed
// Gamma), renders the recorded periods in memory and labels them with the pattern
// analysis (libvision), and writes one HDF5 file. Tasks checkpoint after every
// station and continue from there; their state is read from the files in the sweep
// directory only, so any executor (a local pool, a SLURM job array) can run them.
//
// Layout of a sweep directory DIR (docs/sweeps.md):
//   DIR/sweep.toml        verbatim copy of the sweep description
//   DIR/base_scene.toml   verbatim copy of its base scene
//   DIR/sweep.id          the sweep's identity (hash of the canonical description)
//   DIR/tasks/task_NNNN.h5        finished task (/sweep_task, docs/formats.md)
//   DIR/tasks/task_NNNN.ckpt.h5   stations done so far + the particle state after them
//   DIR/tasks/task_NNNN.failed    last failure message of the task
//
// Thread-safety: free functions are reentrant; a task runs on one thread.
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "shakelab/sim/render.hpp"

namespace shakelab::sim {

struct SweepAxis {
  // A scene key (as `simulate --set`: "fill.steel_layers", "gamma", ...) or "F": the
  // total filling, split equally F_g = F_s = F / 2 (fill.glass_layers, fill.steel_layers).
  std::string key;
  std::vector<double> values;
};

enum class SweepProtocol { kFixed, kUp, kDown, kUpDown };
const char* to_string(SweepProtocol p);  // "fixed", "up", "down", "updown"

struct SweepSpec {
  std::string source;           // the sweep file (messages)
  std::string name;
  std::string base_scene_path;  // resolved against the sweep file's folder
  std::string base_scene_text;
  std::vector<std::string> sets;  // overrides applied to every task ("key=value")
  std::vector<SweepAxis> axes;
  SweepProtocol protocol = SweepProtocol::kUp;
  // Up/down sweeps: the sweep's Gamma range and its stations (ascending, inside
  // the range). Fixed: no stations (the scene's drive.gamma, possibly an axis).
  double gamma_from = 0, gamma_to = 0;
  std::vector<double> stations;
  std::int64_t transient_periods = 50;  // per station, before recording
  std::int64_t record_periods = 20;     // per station, rendered and analysed
  int frames_per_period = 8;            // camera rate = frames_per_period x f
  std::vector<std::int64_t> seeds{1};
  bool patterns = true;        // render + label (else only the particle measures)
  RenderOptions render;        // the camera of the on-the-fly rendering
  std::string canonical;       // every value above, as text (identity)
  std::string id;              // 16 hex digits: FNV-1a of canonical
};

// Reads and validates a sweep description; `base_scene_override` (non-empty) is
// read instead of the file's base_scene (a sweep directory's copy). Throws
// shakelab::Error naming the file, the key and the value.
SweepSpec load_sweep(const std::string& path, const std::string& base_scene_override = "");

struct SweepTask {
  int index = 0;
  std::vector<double> point;  // one value per axis
  std::int64_t seed = 1;
  int direction = 0;          // +1 up, -1 down, 0 fixed Gamma
  std::vector<double> stations;  // Gamma in the order run (one for fixed)
  std::vector<std::string> overrides;  // spec.sets + the point + the seed
};

// The tasks of a sweep: axes (outermost first) x seeds x directions. Checks that
// every task's scene is valid (unknown key, bad value: an Error naming the axis).
std::vector<SweepTask> expand_sweep(const SweepSpec& spec);

// What one station measured (means over its recorded periods).
inline constexpr int kPatternCodes = 8;  // vision::PatternLabel 0..7
struct StationResult {
  double gamma = 0;           // nominal Gamma of the station
  double shake_hz = 0;
  std::int64_t periods = 0;   // transient + recorded
  std::string name;           // whole-run pattern name ("UW+Gas"; "" without patterns)
  int label = 0;              // the label covering the largest width (PatternLabel code)
  std::array<double, kPatternCodes> label_share{};  // share of the width per code
  int rolls = 0;              // convection rolls of the mean mass flux
  double delta_x = 0, delta_z = 0;  // segregation (observables.hpp)
  double energy_ratio = 0;    // E_s/E_g: mean of the per-period cycle ratios
  double cpu_s = 0, wall_s = 0;
  std::int64_t events = 0;
};

struct TaskResult {
  std::string sweep_id;
  int task = 0;
  std::vector<double> point;
  std::int64_t seed = 1;
  int direction = 0;
  bool complete = false;
  std::vector<StationResult> stations;  // done so far, in the order run
};

// Files of task k in a sweep directory.
std::filesystem::path task_file(const std::filesystem::path& dir, int task);
std::filesystem::path task_checkpoint(const std::filesystem::path& dir, int task);
std::filesystem::path task_failed_file(const std::filesystem::path& dir, int task);

enum class TaskState { kPending, kInterrupted, kDone, kFailed };
const char* to_string(TaskState s);
// From the files only: done (final file), failed (.failed newer than any
// checkpoint), interrupted (checkpoint), pending.
TaskState task_state(const std::filesystem::path& dir, int task);

// Prepares DIR for the sweep (copies, identity); throws an Error if DIR holds
// another sweep's tasks (a different sweep.id) or cannot be written.
void prepare_sweep_dir(const SweepSpec& spec, const std::filesystem::path& dir);
// The sweep of a prepared directory (its copies), checking its identity.
SweepSpec load_sweep_dir(const std::filesystem::path& dir);

struct TaskCallbacks {
  std::function<void(const StationResult&, int station, int stations)> station;  // after each
  std::function<bool()> stop;  // polled once per period: true = stop (checkpoint kept)
};
// Runs (or continues) task k of the prepared directory: stations already in its
// checkpoint are kept, the rest run; the checkpoint is rewritten after each station
// and the final file committed at the end (.partial + rename). Returns false when
// stopped. Same task, same result, interrupted or not.
bool run_sweep_task(const std::filesystem::path& dir, int task, const TaskCallbacks& cb = {});

// Task files (final or checkpoint): writer and reader (/sweep_task).
TaskResult read_task_result(const std::filesystem::path& path);

// The merged sweep: every station of every finished task.
struct DiagramPoint {
  std::vector<double> point;
  std::int64_t seed = 1;
  int direction = 0;
  int task = 0;
  StationResult station;
};
struct DiagramData {
  std::string sweep_id, name;
  std::vector<std::string> axis_keys;
  std::vector<DiagramPoint> points;  // task order, then station order
  std::vector<int> missing_tasks;    // not (yet) finished
};
DiagramData merge_sweep(const std::filesystem::path& dir);
// diagram.csv (one row per station; no timings, so that runs compare byte for byte)
// and diagram.h5 (/diagram, docs/formats.md); both through .partial + rename.
void write_diagram_csv(const DiagramData& d, const std::filesystem::path& path);
void write_diagram_h5(const DiagramData& d, const std::filesystem::path& path, const std::string& command_line);

}  // namespace shakelab::sim
