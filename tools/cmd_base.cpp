// shakelab base MOVIE -o base.h5: the base plate's row in every frame, the side
// walls, and the drive measured from the base motion (A, f, phase, Gamma).
#include <cmath>
#include <cstdio>
#include <limits>

#include "common.hpp"
#include "shakelab/sim/render.hpp"
#include "frame_loop.hpp"
#include "shakelab/vision/base_io.hpp"
#include "shakelab/vision/output_file.hpp"

namespace shakelab::tools {

namespace {

struct BaseOpts {
  InputOptions in;
  std::string output;
  vision::BaseOptions base;
  double diameter_px = 0, diameter_m = 0;
};

void run_base(const BaseOpts& o) {
  if (o.output.empty()) throw Error("-o/--output is required (an .h5 file)");
  o.base.validate();
  if ((o.diameter_px > 0) != (o.diameter_m > 0))
    throw Error("--particle-diameter-px and --particle-diameter-m go together (they give the scale in px/m)");
  auto src = open_input(o.in);
  // A simulation file knows where its base really is: the renderer's camera maps
  // the recorded box position to a row, written beside the detected one.
  const auto* rendered = dynamic_cast<const sim::RenderedSource*>(src.get());
  double px_per_m = o.diameter_px > 0 ? o.diameter_px / o.diameter_m : 0;
  if (rendered && !(px_per_m > 0)) px_per_m = rendered->renderer().camera().px_per_m;
  const auto so = o.in.to_source_options();
  const int roi_y = so.roi ? so.roi->y : 0;

  vision::OutputFile out(o.output);
  vision::BaseSeriesBuilder builder(o.base);
  const LoopResult loop = for_each_frame(*src, {"base", src->selected_count(), "frames", o.in.quiet},
                                         [&](const vision::Frame& f) {
                                           double truth = std::numeric_limits<double>::quiet_NaN();
                                           if (rendered) {
                                             const auto& z = rendered->renderer().file().box_z_m();
                                             truth = rendered->renderer().camera().row(z[static_cast<std::size_t>(f.index)]) - roi_y;
                                           }
                                           builder.add(f, truth);
                                           return true;
                                         });
  const vision::BaseSeries& series = builder.finish(o.in.path);
  const vision::BaseDrive drive = vision::measure_drive(series, src->fps(), px_per_m);
  {
    vision::H5Writer h5(out.temp_path().string());
    h5.write_provenance(provenance_for(*src));
    vision::write_base(h5, series, drive, src->info().path, src->fps());
    h5.close();
  }
  commit_or_keep(out, {series.frames(), loop.complete}, "base", "frames");
  std::fprintf(stdout, "%s -> %s\n", vision::summarize(series, drive).c_str(), o.output.c_str());
}

}  // namespace

void add_base_command(CLI::App& app) {
  auto o = std::make_shared<BaseOpts>();
  auto* cmd = app.add_subcommand(
      "base", "Find the base plate in every frame (sub-pixel row) and the side walls, and fit\n"
              "A sin(2 pi f t + phase) + offset to the base motion: the drive measured from the footage");
  add_input_options(cmd, o->in);
  cmd->add_option("-o,--output", o->output, "Output HDF5 file (/base/row_px, /base/time_s, fit attributes)")->required();
  cmd->add_option("--particle-diameter-px", o->diameter_px, "Particle diameter in px (with -m: amplitude in m, Gamma)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--particle-diameter-m", o->diameter_m, "Particle diameter in m")->check(CLI::PositiveNumber);
  cmd->add_option("--min-plate-rows", o->base.min_plate_rows, "Plate thickness in view at least (rows)")
      ->capture_default_str();
  cmd->add_option("--max-step-px", o->base.max_step_px,
                  "Track: candidates within this many px of the previous frame's base (0 = whole frame)")
      ->capture_default_str();
  cmd->callback([o] { run_base(*o); });
}

}  // namespace shakelab::tools
