// shakelab render run.h5 -o sim.mkv: the camera's view of a simulation, as a movie
// in any frame-sink format, with a text sidecar giving the camera geometry.
#include <cmath>
#include <cstdio>
#include <fstream>

#include "common.hpp"
#include "guard.hpp"
#include "frame_loop.hpp"
#include "shakelab/sim/particle_symmetry.hpp"
#include "shakelab/sim/render.hpp"
#include "shakelab/sim/sim_file.hpp"
#include "shakelab/vision/frame_sink.hpp"
#include "shakelab/tools/interrupt.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/tools/progress.hpp"

namespace shakelab::tools {

namespace {
// The geometry an analysis needs to read the rendered movie in physical units.
void write_camera_sidecar(const std::string& path, const std::string& source, const sim::Camera& c, double fps,
                          const sim::SimHeader& h, std::int64_t frames) {
  vision::OutputFile out(path);
  {
    std::ofstream f(out.temp_path());
    if (!f) throw Error("cannot create '" + path + "'");
    f << "# shakelab " << vision::shakelab_version() << " render: camera geometry of the rendered movie\n";
    f << "command_line = " << command_line() << "\n";
    f << "source_file = " << source << "\n";
    f << "frames = " << frames << "\n";
    f << "fps = " << fps << "\n";
    f << "width_px = " << c.width_px << "\nheight_px = " << c.height_px << "\n";
    f << "px_per_diameter = " << c.diameter_px << "\n";
    f << "x0_px = " << c.x0_px << "   # column of the left wall's inner face (x = 0)\n";
    f << "base_row_px = " << c.base_row_px << "   # row of the base surface at rest (z = 0), rows grow down\n";
    f << "shake_hz = " << h.shake_hz << "\ngamma = " << h.gamma << "\n";
    f << "F_glass = " << h.layers(h.n_glass) << "\nF_steel = " << h.layers(h.n_steel) << "\n";
    f << "cell_depth_d = " << sim::cell_depth_d(h) << "   # front to back, particle diameters (--cell-depth-d)\n";
    if (!f) throw Error("cannot write '" + path + "'");
  }
  out.commit();
}
}  // namespace

void add_render_command(CLI::App& app) {
  struct Opts {
    InputOptions in;
    std::string output, thin;
    bool no_sidecar = false, thin_velocities = false;
  };
  auto o = std::make_shared<Opts>();
  auto* cmd = app.add_subcommand(
      "render",
      "Render a simulation file's snapshots as the camera would see the cell's front face\n"
      "(spheres as disks, steel dark, glass light; walls and the moving base drawn).\n"
      "Frame rate = the snapshot rate. Camera settings: the --render-... options");
  add_input_options(cmd, o->in);
  cmd->add_option("-o,--output", o->output,
                  "Output movie: .mkv/.avi (lossless FFV1), .h5 (HDF5 stack /frames) or PNG pattern")
      ->required();
  cmd->add_flag("--no-sidecar", o->no_sidecar, "Do not write OUTPUT_camera.txt (the camera geometry)");
  cmd->add_option("--thin-copy", o->thin,
                  "Also write a thin simulation file (.h5) holding only the rendered frames' snapshots "
                  "(positions; for sample data)");
  cmd->add_flag("--thin-velocities", o->thin_velocities, "Keep velocity_m_s in the thin copy too");
  cmd->callback([o] {
    if (!sim::is_simulation_file(o->in.path))
      throw Error("'" + o->in.path + "' is not a simulation file (expected HDF5 with /sim/species, "
                  "as written by 'shakelab simulate')");
    auto rendered = std::make_unique<sim::RenderedSource>(o->in.path, o->in.to_source_options(), o->in.render);
    const sim::Camera camera = rendered->renderer().camera();
    const sim::SimHeader header = rendered->renderer().file().header();
    auto src = vision::prefetch(std::move(rendered));
    const int w = src->width(), h = src->height();
    require_disk("--render-width/--render-height/--frames: " + std::to_string(w) + " x " + std::to_string(h) +
                     " px x " + std::to_string(src->selected_count()) + " frames",
                 o->output, movie_bytes_lower_bound(w, h, static_cast<double>(src->selected_count()), 1));
    // The cell's depth travels with an HDF5 stack, so that symmetry and patterns weigh
    // its rows by line-of-sight density as they do the simulation file (docs/symmetry.md).
    vision::Attrs frames_attrs;
    if (std::isfinite(sim::cell_depth_d(header))) frames_attrs.push_back({"cell_depth_d", sim::cell_depth_d(header)});
    auto sink = vision::open_frame_sink(o->output, w, h, src->fps(), provenance_for(*src), frames_attrs);
    vision::Image<std::uint8_t> img(w, h);
    const LoopResult r = for_each_frame(*src, {"render", src->selected_count(), "frames", o->in.quiet},
                                        [&](const vision::Frame& f) {
                                          for (int y = 0; y < h; ++y) {
                                            const auto* s = f.pixels.row(y);
                                            auto* d = img.row(y);
                                            for (int x = 0; x < w; ++x) d[x] = static_cast<std::uint8_t>(s[x]);
                                          }
                                          sink->write(img.view());
                                          return true;
                                        });
    if (!r.complete) {
      sink->keep_partial();
      throw Interrupted();
    }
    const std::int64_t n = r.items;
    require_frames(n, o->in.path);
    sink->commit();
    if (!o->thin.empty()) {
      const auto range = o->in.to_source_options().range;
      if (range.step != 1) throw Error("--thin-copy needs a contiguous --frames range (STEP 1)");
      vision::OutputFile thin(o->thin);
      sim::SimFile file(o->in.path);
      sim::write_thin_copy(file, thin.temp_path().string(), range.first, range.last, o->thin_velocities,
                           {command_line(), o->in.path, file.fps()});
      thin.commit();
      std::fprintf(stderr, "render: thin copy of frames %lld:%lld -> %s\n", static_cast<long long>(range.first),
                   static_cast<long long>(range.last < 0 ? file.frame_count() : range.last), o->thin.c_str());
    }
    const std::string sidecar = o->no_sidecar ? "" : side_output_path("render", "camera", o->output);
    if (!sidecar.empty()) write_camera_sidecar(sidecar, o->in.path, camera, src->fps(), header, n);
    std::fprintf(stderr, "render: %lld frames %dx%d at %.6g frames/s, %.4g px/d, base row %.2f -> %s%s%s\n",
                 static_cast<long long>(n), w, h, src->fps(), camera.diameter_px, camera.base_row_px,
                 o->output.c_str(), sidecar.empty() ? "" : ", ", sidecar.c_str());
  });
}

}  // namespace shakelab::tools
