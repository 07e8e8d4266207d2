// One sweep task: stations of Gamma in turn, each simulated, rendered in memory and
// labelled; a checkpoint after each station; the task file at the end (sweep.hpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>

#include "shakelab/sim/particle_symmetry.hpp"
#include "shakelab/sim/run.hpp"
#include "shakelab/sim/run_file.hpp"
#include "shakelab/sim/scene.hpp"
#include "shakelab/sim/sweep.hpp"
#include "shakelab/vision/binarize.hpp"
#include "shakelab/vision/error.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/vision/patterns.hpp"

namespace shakelab::sim {
namespace fs = std::filesystem;

namespace {

std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

// The particles after a station, at a period end (box at z = 0): the next station
// starts from them at t = 0. Written to and read from checkpoints exactly (doubles).
struct StationState {
  std::vector<double> r, v, w;  // N x 3
  std::vector<std::int32_t> species;
  double rest_height_m = 0, rest_phi = 0;
  std::int64_t settle_events = 0;
};

StationState state_of(const Runner& runner) {
  const Simulation& s = runner.sim();
  const double t = s.time();
  StationState st;
  for (int i = 0; i < s.size(); ++i) {
    const Vec3 r = s.position(i, t), v = s.velocity(i, t), w = s.angular_velocity(i);
    for (int k = 0; k < 3; ++k) {
      st.r.push_back(r[k]);
      st.v.push_back(v[k]);
      st.w.push_back(w[k]);
    }
    st.species.push_back(s.particle(i).species);
  }
  st.rest_height_m = runner.rest_height_m();
  st.rest_phi = runner.rest_packing_fraction();
  st.settle_events = runner.settle_events();
  return st;
}

FillResult fill_of(const StationState& st) {
  FillResult f;
  for (std::size_t i = 0; i < st.species.size(); ++i) {
    Particle p;
    p.r = {st.r[3 * i], st.r[3 * i + 1], st.r[3 * i + 2]};
    p.v = {st.v[3 * i], st.v[3 * i + 1], st.v[3 * i + 2]};
    p.w = {st.w[3 * i], st.w[3 * i + 1], st.w[3 * i + 2]};
    p.species = st.species[i];
    f.particles.push_back(p);
  }
  f.rest_height_m = st.rest_height_m;
  f.rest_packing_fraction = st.rest_phi;
  f.settle_events = st.settle_events;
  return f;
}

void write_task(const fs::path& final_path, const TaskResult& r, const StationState* state,
                const std::string& command_line) {
  vision::OutputFile out(final_path);
  {
    vision::H5Writer w(out.temp_path().string());
    w.write_provenance({command_line, "", 0.0});
    w.create_group("/sweep_task");
    const std::size_t n = r.stations.size();
    std::vector<double> gamma, hz, dx, dz, er, cpu, wall, share;
    std::vector<std::int64_t> periods, label, rolls, events;
    std::string names;
    for (const auto& s : r.stations) {
      gamma.push_back(s.gamma);
      hz.push_back(s.shake_hz);
      dx.push_back(s.delta_x);
      dz.push_back(s.delta_z);
      er.push_back(s.energy_ratio);
      cpu.push_back(s.cpu_s);
      wall.push_back(s.wall_s);
      periods.push_back(s.periods);
      label.push_back(s.label);
      rolls.push_back(s.rolls);
      events.push_back(s.events);
      share.insert(share.end(), s.label_share.begin(), s.label_share.end());
      names += s.name + "\n";
    }
    const auto u = [](const char* units) { return vision::Attrs{{"units", std::string(units)}}; };
    if (n > 0) {
      w.write("/sweep_task/gamma", gamma, u("1"));
      w.write("/sweep_task/shake_hz", hz, u("Hz"));
      w.write("/sweep_task/periods", periods, u("periods"));
      w.write("/sweep_task/label", label, {{"units", std::string("code")}, {"codes", vision::pattern_codes()}});
      w.write("/sweep_task/label_share", share.data(), {n, static_cast<hsize_t>(kPatternCodes)},
              {{"units", std::string("1")}, {"axes", std::string("station, label code")}});
      w.write("/sweep_task/rolls", rolls, u("1"));
      w.write("/sweep_task/delta_x", dx, u("1"));
      w.write("/sweep_task/delta_z", dz, u("1"));
      w.write("/sweep_task/energy_ratio", er, u("1"));
      w.write("/sweep_task/events", events, u("1"));
      w.write("/sweep_task/cpu_s", cpu, u("s"));
      w.write("/sweep_task/wall_s", wall, u("s"));
      w.write_string("/sweep_task/names", names);
    }
    w.set_attrs("/sweep_task", {{"sweep_id", r.sweep_id},
                                {"task", static_cast<std::int64_t>(r.task)},
                                {"point", r.point},
                                {"seed", r.seed},
                                {"direction", static_cast<std::int64_t>(r.direction)},
                                {"stations_done", static_cast<std::int64_t>(n)},
                                {"complete", static_cast<std::int64_t>(r.complete ? 1 : 0)}});
    if (state) {
      const auto np = static_cast<hsize_t>(state->species.size());
      w.write("/sweep_task/state/r", state->r.data(), {np, 3}, u("m"));
      w.write("/sweep_task/state/v", state->v.data(), {np, 3}, u("m/s"));
      w.write("/sweep_task/state/w", state->w.data(), {np, 3}, u("rad/s"));
      w.write("/sweep_task/state/species", state->species, u("0 glass, 1 steel"));
      w.set_attrs("/sweep_task/state", {{"rest_height_m", state->rest_height_m},
                                        {"rest_packing_fraction", state->rest_phi},
                                        {"settle_events", state->settle_events}});
    }
    w.close();
  }
  out.commit();
}

StationState read_state(const fs::path& path) {
  vision::H5Reader h(path.string());
  StationState st;
  st.r = h.read<double>("/sweep_task/state/r");
  st.v = h.read<double>("/sweep_task/state/v");
  st.w = h.read<double>("/sweep_task/state/w");
  st.species = h.read<std::int32_t>("/sweep_task/state/species");
  st.rest_height_m = h.attr_double("/sweep_task/state", "rest_height_m");
  st.rest_phi = h.attr_double("/sweep_task/state", "rest_packing_fraction");
  st.settle_events = h.attr_int("/sweep_task/state", "settle_events");
  if (st.r.size() != 3 * st.species.size() || st.v.size() != st.r.size() || st.w.size() != st.r.size())
    throw Error("checkpoint '" + path.string() + "': /sweep_task/state datasets differ in length");
  return st;
}

// The mean mass flux of the recorded periods through the camera (as `patterns` does
// with /sim/fields): cells with a mean solid fraction under 0.1 hold a few passing
// gas grains, not a flow.
vision::MeanFlow flow_of(const FieldAverager& fields, const Camera& cam) {
  vision::MeanFlow f;
  if (fields.samples() == 0) return f;
  const auto phi = fields.solid_fraction();
  const auto vx = fields.mean_velocity(0), vz = fields.mean_velocity(2);
  const double cell = fields.cell_m();
  for (int ix = 0; ix < fields.nx(); ++ix) f.x_px.push_back(cam.column((ix + 0.5) * cell));
  for (int iz = 0; iz < fields.nz(); ++iz) f.z_px.push_back((iz + 0.5) * cell * cam.px_per_m);
  for (std::size_t k = 0; k < vx.size(); ++k) {
    const bool ok = std::isfinite(vx[k]) && std::isfinite(vz[k]) && phi[k] >= 0.1;
    f.vx.push_back(ok ? static_cast<float>(phi[k] * vx[k] * cam.px_per_m) : 0.f);
    f.vz.push_back(ok ? static_cast<float>(phi[k] * vz[k] * cam.px_per_m) : 0.f);
    f.valid.push_back(ok);
  }
  return f;
}

struct StationRun {
  StationResult result;
  StationState end;
  bool complete = false;
};

StationRun run_station(const SweepSpec& spec, const SweepTask& task, double gamma, const StationState* start,
                       const TaskCallbacks& cb) {
  const auto wall0 = std::chrono::steady_clock::now();
  const std::clock_t cpu0 = std::clock();
  auto overrides = task.overrides;
  overrides.push_back("drive.gamma=" + num(gamma));
  const Scene probe = parse_scene(spec.base_scene_text, spec.base_scene_path, overrides);
  const std::int64_t total = spec.transient_periods + spec.record_periods;
  overrides.push_back("run.periods=" + std::to_string(total));
  overrides.push_back("output.frames_fps=" + num(spec.frames_per_period * probe.shake_hz()));
  overrides.push_back("output.sample_hz=0");
  overrides.push_back("output.checkpoint_every_periods=0");
  std::string canonical;
  const Scene scene = parse_scene(spec.base_scene_text, spec.base_scene_path, overrides, &canonical);
  Runner runner(scene, canonical, start ? fill_of(*start) : fill_and_settle(scene));
  Simulation& sim = runner.sim();

  const SimHeader header = header_of(scene, canonical);
  std::vector<std::uint8_t> species;
  for (int i = 0; i < sim.size(); ++i) species.push_back(static_cast<std::uint8_t>(sim.particle(i).species));
  std::unique_ptr<Renderer> renderer;
  std::unique_ptr<vision::PatternAnalyzer> analyzer;
  vision::PatternAnalysisOptions a;
  Camera cam;
  if (spec.patterns) {
    renderer = std::make_unique<Renderer>(header, species, spec.render);
    cam = renderer->camera();
    a.patterns.diameter_px = cam.diameter_px;
    a.profile.max_height_d = scene.height_d - 0.5;  // half a diameter below the lid
    a.profile.two_sided = scene.n_steel() > 0;  // steel renders dark on grey, alone too (as `patterns`)
    auto& so = a.symmetry;
    so.binarize.method = vision::parse_threshold_method("otsu");
    so.column_px = std::max(1, static_cast<int>(std::lround(2 * cam.diameter_px)));  // 2 d columns, as `patterns`
    so.fps = scene.frames_fps;
    so.shake_hz = scene.shake_hz();
    // The bed weight `patterns` picks for this simulation's file (the line-of-sight density
    // through a deep cell), so that a station's labels are those `patterns` gives its frames.
    so.bed_line_density = bed_line_density_for(header);
    a.patterns.validate();
    so.validate();
    analyzer = std::make_unique<vision::PatternAnalyzer>(a, cam.width_px, cam.height_px);
  }
  FieldAverager fields(scene.length_d * scene.diameter_m, scene.height_d * scene.diameter_m,
                       scene.depth_d * scene.diameter_m, scene.field_cell_d * scene.diameter_m,
                       kPi * std::pow(scene.diameter_m, 3) / 6.0);
  vision::Image<std::uint8_t> img8(cam.width_px, cam.height_px);
  vision::Image<std::uint16_t> img16(cam.width_px, cam.height_px);
  std::vector<float> xyz(static_cast<std::size_t>(sim.size()) * 3);
  std::int64_t frame = 0;
  const std::int64_t events0 = sim.stats().events;
  Runner::Callbacks rc;
  rc.frame = [&](const Simulation& s, double t) {
    if (runner.periods_done() < spec.transient_periods) return;
    fields.add(s, t);
    if (!analyzer) return;
    for (int i = 0; i < s.size(); ++i) {
      const Vec3 r = s.position(i, t);
      for (int k = 0; k < 3; ++k) xyz[static_cast<std::size_t>(3 * i + k)] = static_cast<float>(r[k]);
    }
    const double box_z = s.box_z(t);
    renderer->render(xyz.data(), box_z, frame++, img8);
    std::copy(img8.data(), img8.data() + img8.size(), img16.data());
    analyzer->add(img16.view(), 8, cam.row(box_z), cam.row(box_z + header.box_height_m));  // the lid's rows are not bed
  };
  if (cb.stop) rc.stop = cb.stop;
  StationRun out;
  out.complete = runner.run(total, rc);
  if (!out.complete) return out;
  StationResult& r = out.result;
  r.gamma = gamma;
  r.shake_hz = scene.shake_hz();
  r.periods = total;
  double sx = 0, sz = 0, se = 0;
  int n = 0, ne = 0;
  const auto& rows = runner.period_rows();
  for (std::size_t k = static_cast<std::size_t>(spec.transient_periods); k < rows.size(); ++k) {
    sx += rows[k][5];
    sz += rows[k][6];
    ++n;
    if (std::isfinite(rows[k][20])) {
      se += rows[k][20];
      ++ne;
    }
  }
  r.delta_x = n ? sx / n : std::nan("");
  r.delta_z = n ? sz / n : std::nan("");
  r.energy_ratio = ne ? se / ne : std::nan("");
  if (analyzer) {
    const vision::PatternResult p = analyzer->finish(flow_of(fields, cam));
    r.name = p.name;
    r.rolls = static_cast<int>(p.rolls.rolls.size());
    double width = 0;
    for (const auto& c : p.columns) {
      const auto code = static_cast<std::size_t>(c.label);
      if (code < r.label_share.size()) r.label_share[code] += c.end_px - c.begin_px;
      width += c.end_px - c.begin_px;
    }
    for (auto& s : r.label_share) s = width > 0 ? s / width : 0;
    r.label = static_cast<int>(std::max_element(r.label_share.begin(), r.label_share.end()) - r.label_share.begin());
  }
  r.events = sim.stats().events - events0;
  r.cpu_s = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  out.end = state_of(runner);
  return out;
}

}  // namespace

TaskResult read_task_result(const fs::path& path) {
  vision::H5Reader h(path.string());
  if (!h.exists("/sweep_task")) throw Error("'" + path.string() + "' is not a sweep task file (no /sweep_task)");
  TaskResult r;
  r.sweep_id = h.attr_string("/sweep_task", "sweep_id");
  r.task = static_cast<int>(h.attr_int("/sweep_task", "task"));
  r.point = h.attr_doubles("/sweep_task", "point");
  r.seed = h.attr_int("/sweep_task", "seed");
  r.direction = static_cast<int>(h.attr_int("/sweep_task", "direction"));
  r.complete = h.attr_int("/sweep_task", "complete") != 0;
  const auto n = static_cast<std::size_t>(h.attr_int("/sweep_task", "stations_done"));
  if (n == 0) return r;
  const auto gamma = h.read<double>("/sweep_task/gamma"), hz = h.read<double>("/sweep_task/shake_hz");
  const auto dx = h.read<double>("/sweep_task/delta_x"), dz = h.read<double>("/sweep_task/delta_z");
  const auto er = h.read<double>("/sweep_task/energy_ratio"), cpu = h.read<double>("/sweep_task/cpu_s");
  const auto wall = h.read<double>("/sweep_task/wall_s"), share = h.read<double>("/sweep_task/label_share");
  const auto periods = h.read<std::int64_t>("/sweep_task/periods"), label = h.read<std::int64_t>("/sweep_task/label");
  const auto rolls = h.read<std::int64_t>("/sweep_task/rolls"), events = h.read<std::int64_t>("/sweep_task/events");
  const std::string names = h.read_string("/sweep_task/names");
  if (gamma.size() != n || share.size() != n * kPatternCodes)
    throw Error("'" + path.string() + "': /sweep_task datasets do not hold stations_done = " + std::to_string(n) + " stations");
  std::size_t pos = 0;
  for (std::size_t i = 0; i < n; ++i) {
    StationResult s;
    s.gamma = gamma[i];
    s.shake_hz = hz[i];
    s.delta_x = dx[i];
    s.delta_z = dz[i];
    s.energy_ratio = er[i];
    s.cpu_s = cpu[i];
    s.wall_s = wall[i];
    s.periods = periods[i];
    s.label = static_cast<int>(label[i]);
    s.rolls = static_cast<int>(rolls[i]);
    s.events = events[i];
    std::copy(share.begin() + static_cast<std::ptrdiff_t>(i * kPatternCodes),
              share.begin() + static_cast<std::ptrdiff_t>((i + 1) * kPatternCodes), s.label_share.begin());
    const std::size_t e = names.find('\n', pos);
    s.name = names.substr(pos, e == std::string::npos ? std::string::npos : e - pos);
    pos = e == std::string::npos ? names.size() : e + 1;
    r.stations.push_back(s);
  }
  return r;
}

bool run_sweep_task(const fs::path& dir, int task, const TaskCallbacks& cb) {
  const SweepSpec spec = load_sweep_dir(dir);
  const std::vector<SweepTask> tasks = expand_sweep(spec);
  if (task < 0 || task >= static_cast<int>(tasks.size()))
    throw Error("--task " + std::to_string(task) + ": the sweep in '" + dir.string() + "' has tasks 0.." +
                std::to_string(tasks.size() - 1));
  const SweepTask& t = tasks[static_cast<std::size_t>(task)];
  if (fs::exists(task_file(dir, task))) return true;  // finished before
  const std::string cmd = "shakelab sweep-task " + dir.string() + " --task " + std::to_string(task);
  TaskResult r;
  r.sweep_id = spec.id;
  r.task = task;
  r.point = t.point;
  r.seed = t.seed;
  r.direction = t.direction;
  StationState state;
  bool have_state = false;
  const fs::path ckpt = task_checkpoint(dir, task);
  if (fs::exists(ckpt)) {
    const TaskResult done = read_task_result(ckpt);
    if (done.sweep_id != spec.id || done.task != task)
      throw Error("checkpoint '" + ckpt.string() + "' belongs to sweep " + done.sweep_id + " task " +
                  std::to_string(done.task) + ", not to sweep " + spec.id + " task " + std::to_string(task));
    r.stations = done.stations;
    if (!r.stations.empty()) {
      state = read_state(ckpt);
      have_state = true;
    }
  }
  for (std::size_t i = r.stations.size(); i < t.stations.size(); ++i) {
    StationRun s = run_station(spec, t, t.stations[i], have_state ? &state : nullptr, cb);
    if (!s.complete) return false;  // the checkpoint of the last station stays
    r.stations.push_back(s.result);
    state = std::move(s.end);
    have_state = true;
    write_task(ckpt, r, &state, cmd);
    if (cb.station) cb.station(r.stations.back(), static_cast<int>(i), static_cast<int>(t.stations.size()));
  }
  r.complete = true;
  write_task(task_file(dir, task), r, nullptr, cmd);
  std::error_code ec;
  fs::remove(ckpt, ec);
  fs::remove(task_failed_file(dir, task), ec);
  return true;
}

}  // namespace shakelab::sim
