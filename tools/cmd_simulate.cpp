// shakelab simulate SCENE.toml -o run.h5: event-driven simulation of the vibrated
// binary mixture (libsim), with time series, snapshots at a camera rate and
// checkpoints that continue bit-identically (--resume).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>

#include "common.hpp"
#include "shakelab/sim/sim.hpp"
#include "shakelab/vision/error.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/interrupt.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/vision/progress.hpp"

namespace shakelab::tools {
namespace {

struct SimulateOpts {
  std::string scene, output, checkpoint, resume;
  std::vector<std::string> sets;
  std::int64_t periods = -1;
  double frames_fps = -1, sample_hz = -1;
  std::int64_t checkpoint_every = -1;
  bool quiet = false;
};

const std::map<std::string, std::string>& column_units() {
  static const std::map<std::string, std::string> u = {
      {"time_s", "s"}, {"period", "drive periods completed"}, {"shake_hz", "Hz"},
      {"gamma", "1 (nominal 4 pi^2 A f^2 / g)"}, {"box_z_m", "m"}, {"delta_x", "1"}, {"delta_z", "1"},
      {"energy_ratio", "1 (E_s / E_g)"}, {"ke_trans_glass_J", "J"}, {"ke_trans_steel_J", "J"},
      {"ke_rot_glass_J", "J"}, {"ke_rot_steel_J", "J"}, {"com_z_glass_m", "m"}, {"com_z_steel_m", "m"},
      {"granular_temperature_m2_s2", "m^2/s^2"}, {"events", "events since the previous row"},
      {"collisions", "collisions since the previous row"}, {"tc_fraction", "1 (TC collisions / collisions)"},
      {"box_work_J", "J (work of the moving box on the particles since the previous row)"},
      {"loss_J", "J (kinetic energy lost in collisions since the previous row)"},
      {"energy_ratio_cycle", "1 (E_s / E_g of the period's cycle means; NaN in sampled rows)"}};
  return u;
}

void write_series(vision::H5Writer& w, const std::string& group, const std::vector<sim::SeriesRow>& rows) {
  for (std::size_t c = 0; c < sim::kSeriesColumns.size(); ++c) {
    std::vector<double> col;
    col.reserve(rows.size());
    for (const auto& r : rows) col.push_back(r[c]);
    const std::string name = sim::kSeriesColumns[c];
    w.write(group + "/" + name, col, {{"units", column_units().at(name)}});
  }
}

void run_simulate(const SimulateOpts& o) {
  std::vector<std::string> sets = o.sets;
  if (o.periods >= 0) sets.push_back("run.periods=" + std::to_string(o.periods));
  if (o.frames_fps >= 0) sets.push_back("output.frames_fps=" + std::to_string(o.frames_fps));
  if (o.sample_hz >= 0) sets.push_back("output.sample_hz=" + std::to_string(o.sample_hz));
  if (o.checkpoint_every >= 0) sets.push_back("output.checkpoint_every_periods=" + std::to_string(o.checkpoint_every));
  std::string canonical;
  const sim::Scene scene = sim::load_scene(o.scene, sets, &canonical);
  vision::OutputFile out(o.output);
  const std::string ckpt = o.checkpoint.empty() ? sibling(o.output, ".ckpt.h5") : o.checkpoint;

  std::unique_ptr<sim::Runner> runner;
  if (!o.resume.empty()) {
    runner = sim::Runner::resume(o.resume, scene, canonical);
    if (runner->periods_done() > scene.periods)
      throw Error("--periods " + std::to_string(scene.periods) + ": the checkpoint '" + o.resume + "' already has " +
                  std::to_string(runner->periods_done()) + " periods");
  } else {
    if (!o.quiet)
      std::fprintf(stderr, "simulate: filling %d glass + %d steel spheres, settling %.3g s\n", scene.n_glass(),
                   scene.n_steel(), scene.settle_s);
    const sim::FillResult fill = sim::fill_and_settle(scene);
    runner = std::make_unique<sim::Runner>(scene, canonical, fill);
  }
  sim::Simulation& s = runner->sim();
  const int n = s.size();
  const double f = scene.shake_hz();
  const double a_bp = s.drive().amplitude_bp_m();
  const double gamma_bp = s.drive().peak_acceleration_m_s2() / scene.gravity_m_s2;
  if (!o.quiet)
    std::fprintf(stderr,
                 "simulate: %d spheres, f = %.4g Hz, A = %.4g m; Gamma nominal %.4g, of the drive %.4g "
                 "(%s); rest height %.3g d (phi %.3f)\n",
                 n, f, scene.amplitude_m(), scene.gamma, gamma_bp, scene.drive_label().c_str(),
                 runner->rest_height_m() / scene.diameter_m, runner->rest_packing_fraction());

  vision::H5Writer h5(out.temp_path().string());
  h5.write_provenance({command_line(), o.scene, scene.frames_fps});
  for (const char* g : {"/sim", "/sim/series", "/sim/series/period", "/sim/fields"})
    h5.file().createGroup(g);
  std::vector<std::uint8_t> species(static_cast<std::size_t>(n));
  int n_steel = 0;
  for (int i = 0; i < n; ++i) {
    species[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(s.particle(i).species);
    n_steel += s.particle(i).species;
  }
  h5.write("/sim/species", species, {{"units", std::string("0 = glass, 1 = steel")}});
  std::unique_ptr<vision::H5Appender<double>> snap_t, snap_z;
  std::unique_ptr<vision::H5Appender<float>> snap_r, snap_v, snap_w;
  const std::int64_t first_frame = runner->frames_done();
  if (scene.frames_fps > 0) {
    const std::vector<hsize_t> rec{static_cast<hsize_t>(n), 3};
    const vision::Attrs ax{{"axes", std::string("frame, particle, (x, y, z) lab frame")}};
    snap_t = std::make_unique<vision::H5Appender<double>>(h5, "/sim/snapshots/time_s", std::vector<hsize_t>{},
                                                          vision::Attrs{{"units", std::string("s")}}, 256);
    snap_z = std::make_unique<vision::H5Appender<double>>(
        h5, "/sim/snapshots/box_z_m", std::vector<hsize_t>{},
        vision::Attrs{{"units", std::string("m")}, {"definition", std::string("base height z_box(t), bi-parabolic")}}, 256);
    auto attrs = [&](const char* units) { vision::Attrs a = ax; a.push_back({"units", std::string(units)}); return a; };
    snap_r = std::make_unique<vision::H5Appender<float>>(h5, "/sim/snapshots/position_m", rec, attrs("m"), 4);
    snap_v = std::make_unique<vision::H5Appender<float>>(h5, "/sim/snapshots/velocity_m_s", rec, attrs("m/s"), 4);
    snap_w = std::make_unique<vision::H5Appender<float>>(h5, "/sim/snapshots/angular_velocity_rad_s", rec,
                                                         attrs("rad/s"), 4);
    h5.set_attrs("/sim/snapshots", {{"fps", scene.frames_fps}, {"first_frame_index", first_frame}});
  }
  std::vector<float> buf_r(static_cast<std::size_t>(n) * 3), buf_v(buf_r.size()), buf_w(buf_r.size());

  sim::Runner::Callbacks cb;
  cb.frame = [&](const sim::Simulation& sim, double t) {
    if (!snap_t) return;
    for (int i = 0; i < n; ++i) {
      const sim::Vec3 r = sim.position(i, t), v = sim.velocity(i, t), w = sim.angular_velocity(i);
      for (int k = 0; k < 3; ++k) {
        const auto j = static_cast<std::size_t>(3 * i + k);
        buf_r[j] = static_cast<float>(r[k]);
        buf_v[j] = static_cast<float>(v[k]);
        buf_w[j] = static_cast<float>(w[k]);
      }
    }
    const double z = sim.box_z(t);
    snap_t->append(&t);
    snap_z->append(&z);
    snap_r->append(buf_r.data());
    snap_v->append(buf_v.data());
    snap_w->append(buf_w.data());
  };
  cb.checkpoint = [&] {
    runner->write_checkpoint(ckpt);
    h5.file().flush(H5F_SCOPE_GLOBAL);
  };
  vision::Progress bar("simulate", scene.periods, "periods", o.quiet);
  const auto wall0 = std::chrono::steady_clock::now();
  const std::int64_t events0 = s.stats().events;
  cb.progress = [&](std::int64_t done) {
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    char d[64];
    std::snprintf(d, sizeof d, "events/s %.3g", sec > 0 ? static_cast<double>(s.stats().events - events0) / sec : 0.0);
    bar.set_detail(d);
    bar.update(done);
  };
  cb.stop = [] { return vision::interrupt_requested(); };
  const bool complete = runner->run(scene.periods, cb);
  bar.finish();
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

  write_series(h5, "/sim/series/period", runner->period_rows());
  h5.set_attrs("/sim/series/period", {{"definition", std::string("one row per drive period, at phase 0 (period end)")}});
  if (scene.sample_hz > 0) {
    h5.file().createGroup("/sim/series/sampled");
    write_series(h5, "/sim/series/sampled", runner->sampled_rows());
    h5.set_attrs("/sim/series/sampled", {{"rate_hz", scene.sample_hz}});
  }
  const auto& fields = runner->fields();
  const std::vector<hsize_t> fd{static_cast<hsize_t>(fields.nz()), static_cast<hsize_t>(fields.nx())};
  const vision::Attrs fax{{"axes", std::string("z (from the base, up), x (right)")}};
  auto fa = [&](const char* u) { vision::Attrs a = fax; a.push_back({"units", std::string(u)}); return a; };
  h5.write("/sim/fields/solid_fraction", fields.solid_fraction().data(), fd, fa("1"));
  h5.write("/sim/fields/vx_m_s", fields.mean_velocity(0).data(), fd, fa("m/s"));
  h5.write("/sim/fields/vz_m_s", fields.mean_velocity(2).data(), fd, fa("m/s"));
  h5.set_attrs("/sim/fields", {{"cell_m", fields.cell_m()}, {"samples", fields.samples()},
                               {"definition", std::string("time averages over 20 phases per period, averaged over y")}});
  const sim::Stats& st = s.stats();
  const double coll = static_cast<double>(st.pair_collisions + st.wall_collisions);
  h5.set_attrs("/sim", {{"particle_diameter_m", scene.diameter_m},
                        {"box_length_m", scene.length_d * scene.diameter_m},
                        {"box_depth_m", scene.depth_d * scene.diameter_m},
                        {"box_height_m", scene.height_d * scene.diameter_m},
                        {"shake_hz", f},
                        {"amplitude_m", scene.amplitude_m()},
                        {"amplitude_bp_m", a_bp},
                        {"gamma", scene.gamma},
                        {"gamma_bp", gamma_bp},
                        {"drive_match", scene.drive_label()},
                        {"gravity_m_s2", scene.gravity_m_s2},
                        {"periodic_y", std::int64_t{scene.periodic_y ? 1 : 0}},
                        {"seed", scene.seed},
                        {"n_particles", std::int64_t{n}},
                        {"n_glass", std::int64_t{n - n_steel}},
                        {"n_steel", std::int64_t{n_steel}},
                        {"mass_glass_kg", s.config().mass_kg[0]},
                        {"mass_steel_kg", s.config().mass_kg[1]},
                        {"tc_s", scene.tc_s},
                        {"scene_toml", canonical},
                        {"rest_height_m", runner->rest_height_m()},
                        {"rest_packing_fraction", runner->rest_packing_fraction()},
                        {"periods", runner->periods_done()},
                        {"time_s", s.time()},
                        {"events", st.events},
                        {"tc_fraction", coll > 0 ? static_cast<double>(st.tc_collisions) / coll : 0.0},
                        {"wall_clock_s", wall_s},
                        {"resumed_from", o.resume},
                        {"checkpoint_file", ckpt},
                        {"complete", std::int64_t{complete ? 1 : 0}}});
  h5.close();
  runner->write_checkpoint(ckpt);
  if (!complete) {
    out.keep_partial();
    std::fprintf(stderr, "simulate: interrupted after %lld periods; checkpoint %s; output kept as %s (complete=0)\n",
                 static_cast<long long>(runner->periods_done()), ckpt.c_str(), out.temp_path().c_str());
    throw Interrupted();
  }
  out.commit();
  if (!o.quiet)
    std::fprintf(stderr, "simulate: %lld periods, %lld events in %.1f s (%.3g events/s) -> %s (checkpoint %s)\n",
                 static_cast<long long>(runner->periods_done()), static_cast<long long>(st.events - events0), wall_s,
                 wall_s > 0 ? static_cast<double>(st.events - events0) / wall_s : 0.0, o.output.c_str(), ckpt.c_str());
}

}  // namespace

void add_simulate_command(CLI::App& app) {
  auto o = std::make_shared<SimulateOpts>();
  auto* cmd = app.add_subcommand(
      "simulate",
      "Event-driven simulation of the vertically vibrated glass/steel mixture (SI units).\n"
      "The scene (TOML, see docs/simulation.md and sample_data/scenes/) gives the box, drive\n"
      "(gamma, amplitude in diameters), collision laws, fill (layers) and outputs.");
  cmd->add_option("scene", o->scene, "Scene file (TOML)")->required()->check(CLI::ExistingFile);
  cmd->add_option("-o,--output", o->output, "Output HDF5 file (written as NAME.partial.h5, renamed when complete)")
      ->required();
  cmd->add_option("--set", o->sets, "Override a scene key: KEY=VALUE (e.g. --set gamma=12 --set fill.steel_layers=1.5)");
  cmd->add_option("--periods", o->periods, "Drive periods to simulate in total (overrides run.periods)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--frames-fps", o->frames_fps, "Store particle snapshots at this rate (frames/s; 0 = none)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--sample-hz", o->sample_hz, "Also sample the time series at this rate (Hz; 0 = once per period)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--checkpoint-every", o->checkpoint_every, "Write a checkpoint every N periods (0 = only at the end)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--checkpoint", o->checkpoint, "Checkpoint file (default: OUTPUT with extension .ckpt.h5)");
  cmd->add_option("--resume", o->resume,
                  "Continue bit-identically from this checkpoint (same scene; --periods is the new total)");
  cmd->add_flag("-q,--quiet", o->quiet, "No progress bar or summary");
  cmd->callback([o] { run_simulate(*o); });
}

}  // namespace shakelab::tools
