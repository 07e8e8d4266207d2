// Sweep descriptions, their tasks and the sweep directory (sweep.hpp).
#include "shakelab/sim/sweep.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <toml++/toml.h>

#include "shakelab/sim/scene.hpp"
#include "shakelab/vision/error.hpp"

namespace shakelab::sim {
namespace fs = std::filesystem;

namespace {

std::string read_text(const fs::path& p, const std::string& what) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw Error(what + " '" + p.string() + "': cannot be read");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_text(const fs::path& p, const std::string& text) {
  const fs::path tmp = p.string() + ".partial";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error("cannot write '" + tmp.string() + "'");
    out << text;
    if (!out.flush()) throw Error("cannot write '" + tmp.string() + "'");
  }
  fs::rename(tmp, p);
}

std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

// Keys a sweep file may hold (anything else is a typo: an error).
const std::vector<std::string>& known_keys() {
  static const std::vector<std::string> k{"sweep.name", "sweep.base_scene", "sweep.seeds", "sweep.repeats", "set",
                                          "axis", "protocol.kind", "protocol.gamma_from", "protocol.gamma_to",
                                          "protocol.stations", "protocol.transient_periods",
                                          "protocol.record_periods", "protocol.frames_per_period",
                                          "measure.patterns", "render.width_px", "render.noise_sigma",
                                          "render.seed"};
  return k;
}

void check_keys(const toml::table& t, const std::string& where) {
  for (const auto& [k1, v1] : t) {
    const std::string a(k1.str());
    if (a == "set" || a == "axis") continue;
    if (!v1.is_table()) throw Error(where + ": unknown key '" + a + "' (expected sections [sweep], [set], [[axis]], [protocol], [measure], [render])");
    for (const auto& [k2, v2] : *v1.as_table()) {
      const std::string full = a + "." + std::string(k2.str());
      if (std::find(known_keys().begin(), known_keys().end(), full) == known_keys().end())
        throw Error(where + ": unknown key '" + full + "' (docs/sweeps.md lists the keys)");
    }
  }
}

double get_number(const toml::node& n, const std::string& where, const std::string& key) {
  if (auto v = n.value<double>()) return *v;
  throw Error(where + ": key '" + key + "': expected a number");
}

std::vector<double> get_numbers(const toml::node* n, const std::string& where, const std::string& key) {
  std::vector<double> out;
  if (!n) return out;
  const toml::array* a = n->as_array();
  if (!a) throw Error(where + ": key '" + key + "': expected an array of numbers");
  for (const auto& e : *a) out.push_back(get_number(e, where, key));
  return out;
}

std::int64_t get_int(const toml::table& t, const std::string& path, std::int64_t def, const std::string& where) {
  const auto n = t.at_path(path);
  if (!n) return def;
  if (auto v = n.value_exact<std::int64_t>()) return *v;
  throw Error(where + ": key '" + path + "': expected an integer");
}

// Scene overrides for an axis value.
std::vector<std::string> axis_overrides(const std::string& key, double v) {
  if (key == "F") return {"fill.glass_layers=" + num(v / 2), "fill.steel_layers=" + num(v / 2)};
  return {key + "=" + num(v)};
}

}  // namespace

const char* to_string(SweepProtocol p) {
  switch (p) {
    case SweepProtocol::kFixed: return "fixed";
    case SweepProtocol::kUp: return "up";
    case SweepProtocol::kDown: return "down";
    case SweepProtocol::kUpDown: return "updown";
  }
  return "?";
}

SweepSpec load_sweep(const std::string& path, const std::string& base_scene_override) {
  const std::string where = "sweep '" + path + "'";
  SweepSpec s;
  s.source = path;
  toml::table t;
  try {
    t = toml::parse(read_text(path, "sweep"), path);
  } catch (const toml::parse_error& e) {
    std::ostringstream m;
    m << where << ": TOML syntax error at line " << e.source().begin.line << ": " << e.description();
    throw Error(m.str());
  }
  check_keys(t, where);
  s.name = t.at_path("sweep.name").value_or(std::string("sweep"));
  const auto base = t.at_path("sweep.base_scene").value<std::string>();
  if (!base) throw Error(where + ": key 'sweep.base_scene' is required (a scene file, relative to the sweep file)");
  s.base_scene_path = base_scene_override.empty() ? (fs::path(path).parent_path() / *base).string() : base_scene_override;
  s.base_scene_text = read_text(s.base_scene_path, where + ": sweep.base_scene");
  if (const toml::table* set = t["set"].as_table())
    for (const auto& [k, v] : *set) {
      std::ostringstream val;
      if (v.is_string()) val << '"' << *v.value<std::string>() << '"';
      else if (v.is_boolean()) val << (*v.value<bool>() ? "true" : "false");
      else if (v.is_integer()) val << *v.value<std::int64_t>();
      else if (v.is_floating_point()) val << num(*v.value<double>());
      else throw Error(where + ": [set] key '" + std::string(k.str()) + "': expected a string, number or boolean");
      s.sets.push_back(std::string(k.str()) + "=" + val.str());
    }
  if (const toml::node* ax = t.get("axis")) {
    const toml::array* arr = ax->as_array();
    if (!arr || !arr->is_array_of_tables()) throw Error(where + ": 'axis' must be an array of tables ([[axis]])");
    for (const auto& e : *arr) {
      const toml::table& a = *e.as_table();
      for (const auto& [k, v] : a)
        if (k.str() != "key" && k.str() != "values")
          throw Error(where + ": [[axis]] unknown key '" + std::string(k.str()) + "' (expected key, values)");
      SweepAxis axis;
      axis.key = a["key"].value_or(std::string());
      if (axis.key.empty()) throw Error(where + ": [[axis]] needs key = \"SCENE.KEY\" (or \"F\")");
      axis.values = get_numbers(a.get("values"), where, "axis " + axis.key + " values");
      if (axis.values.empty()) throw Error(where + ": axis '" + axis.key + "': values is empty (the grid has no point)");
      for (const auto& other : s.axes)
        if (other.key == axis.key) throw Error(where + ": axis '" + axis.key + "' is given twice");
      std::vector<double> sorted = axis.values;
      std::sort(sorted.begin(), sorted.end());
      if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end())
        throw Error(where + ": axis '" + axis.key + "': repeated value (the grid would hold a point twice)");
      s.axes.push_back(axis);
    }
  }
  for (const auto& a : s.axes)
    if (a.key == "F")
      for (const auto& b : s.axes)
        if (b.key == "fill.glass_layers" || b.key == "fill.steel_layers" || b.key == "glass_layers" || b.key == "steel_layers")
          throw Error(where + ": axes 'F' and '" + b.key + "' both set the filling (inconsistent grid)");
  const std::string kind = t.at_path("protocol.kind").value_or(std::string("up"));
  if (kind == "fixed") s.protocol = SweepProtocol::kFixed;
  else if (kind == "up") s.protocol = SweepProtocol::kUp;
  else if (kind == "down") s.protocol = SweepProtocol::kDown;
  else if (kind == "updown") s.protocol = SweepProtocol::kUpDown;
  else throw Error(where + ": key 'protocol.kind' = \"" + kind + "\": expected \"fixed\", \"up\", \"down\" or \"updown\"");
  s.stations = get_numbers(t.at_path("protocol.stations").node(), where, "protocol.stations");
  const bool gamma_axis = std::any_of(s.axes.begin(), s.axes.end(),
                                      [](const SweepAxis& a) { return a.key == "gamma" || a.key == "drive.gamma"; });
  if (s.protocol == SweepProtocol::kFixed) {
    if (!s.stations.empty()) throw Error(where + ": protocol.kind = \"fixed\" takes no protocol.stations (Gamma is the scene's drive.gamma or an axis)");
  } else {
    if (gamma_axis) throw Error(where + ": an axis over drive.gamma and a sweep protocol (\"" + kind + "\") are inconsistent: the stations give Gamma");
    if (const auto n = t.at_path("protocol.gamma_from").node()) s.gamma_from = get_number(*n, where, "protocol.gamma_from");
    if (const auto n = t.at_path("protocol.gamma_to").node()) s.gamma_to = get_number(*n, where, "protocol.gamma_to");
    if (!(s.gamma_from > 0) || !(s.gamma_to > s.gamma_from))
      throw Error(where + ": protocol.gamma_from = " + num(s.gamma_from) + ", gamma_to = " + num(s.gamma_to) + ": expected 0 < gamma_from < gamma_to");
    if (s.stations.empty()) throw Error(where + ": protocol.stations is empty: a sweep needs at least one Gamma station");
    for (std::size_t i = 0; i < s.stations.size(); ++i) {
      const double g = s.stations[i];
      if (!(g >= s.gamma_from && g <= s.gamma_to))
        throw Error(where + ": protocol.stations[" + std::to_string(i) + "] = " + num(g) + " is outside the sweep range [" +
                    num(s.gamma_from) + ", " + num(s.gamma_to) + "]");
      if (i > 0 && !(g > s.stations[i - 1]))
        throw Error(where + ": protocol.stations must be strictly ascending (stations[" + std::to_string(i) + "] = " + num(g) + ")");
    }
  }
  s.transient_periods = get_int(t, "protocol.transient_periods", s.transient_periods, where);
  s.record_periods = get_int(t, "protocol.record_periods", s.record_periods, where);
  s.frames_per_period = static_cast<int>(get_int(t, "protocol.frames_per_period", s.frames_per_period, where));
  if (s.transient_periods < 0) throw Error(where + ": protocol.transient_periods = " + std::to_string(s.transient_periods) + ": must be >= 0");
  if (s.record_periods < 1) throw Error(where + ": protocol.record_periods = " + std::to_string(s.record_periods) + ": must be >= 1");
  if (s.frames_per_period < 4) throw Error(where + ": protocol.frames_per_period = " + std::to_string(s.frames_per_period) + ": must be >= 4 (the temporal symmetry needs 4 frames a period)");
  if (const toml::node* seeds = t.at_path("sweep.seeds").node()) {
    const toml::array* a = seeds->as_array();
    if (!a || a->empty()) throw Error(where + ": sweep.seeds: expected a non-empty array of integers");
    s.seeds.clear();
    for (const auto& e : *a) {
      auto v = e.value_exact<std::int64_t>();
      if (!v) throw Error(where + ": sweep.seeds: expected integers");
      s.seeds.push_back(*v);
    }
    if (t.at_path("sweep.repeats")) throw Error(where + ": give sweep.seeds or sweep.repeats, not both");
  } else if (t.at_path("sweep.repeats")) {
    const std::int64_t r = get_int(t, "sweep.repeats", 1, where);
    if (r < 1) throw Error(where + ": sweep.repeats = " + std::to_string(r) + ": must be >= 1");
    s.seeds.clear();
    for (std::int64_t k = 1; k <= r; ++k) s.seeds.push_back(k);
  }
  s.patterns = t.at_path("measure.patterns").value_or(true);
  s.render.width_px = static_cast<int>(get_int(t, "render.width_px", 516, where));
  if (const auto n = t.at_path("render.noise_sigma").node()) s.render.noise_sigma = get_number(*n, where, "render.noise_sigma");
  s.render.seed = static_cast<std::uint64_t>(get_int(t, "render.seed", 1, where));
  try {
    s.render.validate();
  } catch (const Error& e) {
    throw Error(where + ": [render]: " + e.what());
  }
  // The identity: everything that changes a result.
  std::string base_canonical;
  try {
    parse_scene(s.base_scene_text, s.base_scene_path, s.sets, &base_canonical);
  } catch (const Error& e) {
    throw Error(where + ": base scene with [set]: " + e.what());
  }
  std::ostringstream c;
  c << "name=" << s.name << "\nprotocol=" << to_string(s.protocol) << "\ngamma_from=" << num(s.gamma_from)
    << "\ngamma_to=" << num(s.gamma_to) << "\nstations=";
  for (double g : s.stations) c << num(g) << ",";
  c << "\ntransient=" << s.transient_periods << "\nrecord=" << s.record_periods << "\nfpp=" << s.frames_per_period
    << "\nseeds=";
  for (auto k : s.seeds) c << k << ",";
  c << "\npatterns=" << s.patterns << "\nrender=" << s.render.width_px << "," << num(s.render.noise_sigma) << ","
    << s.render.seed << "\n";
  for (const auto& a : s.axes) {
    c << "axis " << a.key << "=";
    for (double v : a.values) c << num(v) << ",";
    c << "\n";
  }
  c << "[base scene]\n" << base_canonical;
  s.canonical = c.str();
  char id[32];
  std::snprintf(id, sizeof id, "%016llx", static_cast<unsigned long long>(fnv1a(s.canonical)));
  s.id = id;
  return s;
}

std::vector<SweepTask> expand_sweep(const SweepSpec& spec) {
  std::vector<std::vector<double>> points{{}};
  for (const auto& a : spec.axes) {
    std::vector<std::vector<double>> next;
    for (const auto& p : points)
      for (double v : a.values) {
        auto q = p;
        q.push_back(v);
        next.push_back(q);
      }
    points = next;
  }
  std::vector<int> dirs;
  switch (spec.protocol) {
    case SweepProtocol::kFixed: dirs = {0}; break;
    case SweepProtocol::kUp: dirs = {1}; break;
    case SweepProtocol::kDown: dirs = {-1}; break;
    case SweepProtocol::kUpDown: dirs = {1, -1}; break;
  }
  std::vector<SweepTask> tasks;
  for (const auto& p : points)
    for (auto seed : spec.seeds)
      for (int d : dirs) {
        SweepTask t;
        t.index = static_cast<int>(tasks.size());
        t.point = p;
        t.seed = seed;
        t.direction = d;
        t.overrides = spec.sets;
        for (std::size_t i = 0; i < p.size(); ++i)
          for (auto& o : axis_overrides(spec.axes[i].key, p[i])) t.overrides.push_back(o);
        t.overrides.push_back("seed=" + std::to_string(seed));
        if (d == 0) {
          t.stations = {parse_scene(spec.base_scene_text, spec.base_scene_path, t.overrides).gamma};
        } else {
          t.stations = spec.stations;
          if (d < 0) std::reverse(t.stations.begin(), t.stations.end());
        }
        // Every station's scene must be valid before anything runs.
        for (double g : t.stations) {
          auto o = t.overrides;
          o.push_back("drive.gamma=" + num(g));
          try {
            parse_scene(spec.base_scene_text, spec.base_scene_path, o);
          } catch (const Error& e) {
            std::string point;
            for (std::size_t i = 0; i < p.size(); ++i) point += (i ? ", " : "") + spec.axes[i].key + " = " + num(p[i]);
            throw Error("sweep '" + spec.source + "': task at " + (point.empty() ? "the base scene" : point) +
                        ", Gamma = " + num(g) + ": " + e.what());
          }
        }
        tasks.push_back(std::move(t));
      }
  return tasks;
}

fs::path task_file(const fs::path& dir, int task) {
  char b[64];
  std::snprintf(b, sizeof b, "task_%04d.h5", task);
  return dir / "tasks" / b;
}
fs::path task_checkpoint(const fs::path& dir, int task) {
  char b[64];
  std::snprintf(b, sizeof b, "task_%04d.ckpt.h5", task);
  return dir / "tasks" / b;
}
fs::path task_failed_file(const fs::path& dir, int task) {
  char b[64];
  std::snprintf(b, sizeof b, "task_%04d.failed", task);
  return dir / "tasks" / b;
}

const char* to_string(TaskState s) {
  switch (s) {
    case TaskState::kPending: return "pending";
    case TaskState::kInterrupted: return "interrupted";
    case TaskState::kDone: return "done";
    case TaskState::kFailed: return "failed";
  }
  return "?";
}

TaskState task_state(const fs::path& dir, int task) {
  std::error_code ec;
  if (fs::exists(task_file(dir, task), ec)) return TaskState::kDone;
  const bool failed = fs::exists(task_failed_file(dir, task), ec);
  const bool ckpt = fs::exists(task_checkpoint(dir, task), ec);
  if (failed && (!ckpt || fs::last_write_time(task_failed_file(dir, task), ec) >=
                              fs::last_write_time(task_checkpoint(dir, task), ec)))
    return TaskState::kFailed;
  return ckpt ? TaskState::kInterrupted : TaskState::kPending;
}

void prepare_sweep_dir(const SweepSpec& spec, const fs::path& dir) {
  std::error_code ec;
  if (fs::exists(dir / "sweep.id", ec)) {
    const std::string old = read_text(dir / "sweep.id", "sweep directory");
    const std::string old_id = old.substr(0, old.find('\n'));
    if (old_id != spec.id)
      throw Error("output directory '" + dir.string() + "' holds the tasks of another sweep (id " + old_id + ", '" +
                  dir.string() + "/sweep.toml'), not of '" + spec.source + "' (id " + spec.id +
                  "): choose another directory or remove it");
    return;
  }
  if (fs::exists(dir / "tasks", ec) && !fs::is_empty(dir / "tasks", ec))
    throw Error("output directory '" + dir.string() + "' holds task files but no sweep.id: not a sweep directory of '" +
                spec.source + "'");
  fs::create_directories(dir / "tasks", ec);
  if (ec) throw Error("output directory '" + dir.string() + "': cannot be created: " + ec.message());
  write_text(dir / "sweep.toml", read_text(spec.source, "sweep"));
  write_text(dir / "base_scene.toml", spec.base_scene_text);
  write_text(dir / "sweep.canonical", spec.canonical);
  write_text(dir / "sweep.id", spec.id + "\n");  // last: its presence marks a prepared directory
}

SweepSpec load_sweep_dir(const fs::path& dir) {
  std::error_code ec;
  if (!fs::exists(dir / "sweep.id", ec))
    throw Error("'" + dir.string() + "' is not a sweep directory (no sweep.id; made by `shakelab sweep`)");
  SweepSpec s = load_sweep((dir / "sweep.toml").string(), (dir / "base_scene.toml").string());
  const std::string id = read_text(dir / "sweep.id", "sweep directory");
  if (id.substr(0, id.find('\n')) != s.id)
    throw Error("sweep directory '" + dir.string() + "': sweep.id does not match its sweep.toml (edited by hand?)");
  return s;
}

}  // namespace shakelab::sim
