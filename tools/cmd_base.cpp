// shakelab base MOVIE -o base.h5: the base plate's row in every frame, the side
// walls, and the drive measured from the base motion (A, f, phase, Gamma).
#include <cmath>
#include <cstdio>
#include <limits>

#include "common.hpp"
#include "shakelab/sim/render.hpp"
#include "shakelab/vision/base.hpp"
#include "shakelab/tools/interrupt.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/tools/progress.hpp"

namespace shakelab::tools {

namespace {

struct BaseOpts {
  InputOptions in;
  std::string output;
  vision::BaseOptions base;
  double diameter_px = 0, diameter_m = 0;
};

void to_unit_float(const vision::Frame& f, vision::Image<float>& out) {
  out.resize(f.width(), f.height());
  const float s = static_cast<float>(1.0 / f.max_level());
  for (int y = 0; y < f.height(); ++y) {
    const auto* r = f.pixels.row(y);
    float* o = out.row(y);
    for (int x = 0; x < f.width(); ++x) o[x] = r[x] * s;
  }
}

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
  vision::H5Writer h5(out.temp_path().string());
  h5.write_provenance(provenance_for(*src));
  std::vector<double> row_px, time_s, true_row_px;
  std::vector<std::int64_t> frame_index, columns;
  vision::Walls walls;
  std::string first_reason;
  std::int64_t first_fail = -1, found = 0;
  Progress bar("base", src->selected_count(), "frames", o.in.quiet);
  vision::Frame f;
  vision::Image<float> img;
  double previous = std::numeric_limits<double>::quiet_NaN();
  while (src->next(f)) {
    to_unit_float(f, img);
    // Walls are static: found once, on the first frame.
    if (frame_index.empty()) walls = vision::detect_walls(img.view());
    const auto b = vision::detect_base(img.view(), walls, o.base, previous);
    frame_index.push_back(f.index);
    time_s.push_back(f.time_s);
    row_px.push_back(b.found ? b.row_px : std::numeric_limits<double>::quiet_NaN());
    columns.push_back(b.columns_used);
    if (b.found) {
      ++found;
      previous = b.row_px;
    } else if (first_fail < 0) {
      first_fail = f.index;
      first_reason = b.reason;
    }
    if (rendered) {
      const auto& z = rendered->renderer().file().box_z_m();
      true_row_px.push_back(rendered->renderer().camera().row(z[static_cast<std::size_t>(f.index)]) - roi_y);
    }
    bar.update(static_cast<std::int64_t>(frame_index.size()));
    throw_if_interrupted();
  }
  bar.finish();
  const auto n = static_cast<std::int64_t>(frame_index.size());
  if (n == 0) throw Error("'" + o.in.path + "': the frame range selects no frames");
  // Most frames must show the base; a few failures (a particle cloud hiding it)
  // are recorded as NaN and left out of the fit.
  if (2 * found < n)
    throw Error("'" + o.in.path + "': no base found in " + std::to_string(n - found) + " of " + std::to_string(n) +
                " frames; first, frame " + std::to_string(first_fail) + ": " + first_reason);

  const auto cr = [](const char* s) { return std::string(s); };
  h5.write("/base/row_px", row_px,
           {{"units", cr("px")},
            {"definition", cr("continuous image row of the base plate's top surface; rows grow downward, pixel row i "
                              "covers [i, i+1); NaN where no base was found")}});
  h5.write("/base/time_s", time_s, {{"units", cr("s")}, {"definition", cr("frame time (frame_index / fps; 0 if unknown)")}});
  h5.write("/base/frame_index", frame_index, {{"units", cr("frame number in source")}});
  h5.write("/base/columns_used", columns, {{"units", cr("columns")}, {"definition", cr("columns with a clean plate edge")}});
  if (rendered)
    h5.write("/base/true_row_px", true_row_px,
             {{"units", cr("px")}, {"definition", cr("row of the simulation's recorded box position (renderer camera)")}});
  vision::Attrs attrs{{"source_file", src->info().path},
                      {"fps", src->fps()},
                      {"frames", n},
                      {"frames_found", found},
                      {"wall_left_px", std::int64_t{walls.left_found ? walls.left_px : -1}},
                      {"wall_right_px", std::int64_t{walls.right_found ? walls.right_px : -1}},
                      {"walls_note", cr("first column inside the cell / one past the last; -1 = no wall found")}};
  std::string line = "base: " + std::to_string(found) + " of " + std::to_string(n) + " frames";
  char buf[512];
  if (rendered) {
    double worst = 0;
    for (std::size_t i = 0; i < row_px.size(); ++i)
      if (std::isfinite(row_px[i])) worst = std::max(worst, std::abs(row_px[i] - true_row_px[i]));
    attrs.push_back({"max_row_error_px", worst});
    std::snprintf(buf, sizeof buf, ", max |row - true row| %.3f px", worst);
    line += buf;
  }
  if (!(src->fps() > 0)) {
    attrs.push_back({"fit", cr("none: the input stores no frame rate (give --fps)")});
    line += "; no fit: the input stores no frame rate (give --fps)";
  } else {
    const auto fit = vision::fit_sine(time_s, row_px, 0.0);
    if (!fit.ok) {
      attrs.push_back({"fit", "none: " + fit.reason});
      line += "; no fit: " + fit.reason;
    } else {
      attrs.push_back({"fit", cr("row_px = offset_px + amplitude_px sin(2 pi frequency_hz time_s + phase_rad)")});
      attrs.push_back({"amplitude_px", fit.amplitude_px});
      attrs.push_back({"frequency_hz", fit.frequency_hz});
      attrs.push_back({"phase_rad", fit.phase_rad});
      attrs.push_back({"offset_px", fit.offset_px});
      attrs.push_back({"residual_px", fit.residual_px});
      std::snprintf(buf, sizeof buf, ": A = %.4g px, f = %.6g Hz, phase = %.4f rad, offset = %.2f px, residual = %.3g px",
                    fit.amplitude_px, fit.frequency_hz, fit.phase_rad, fit.offset_px, fit.residual_px);
      line += buf;
      if (px_per_m > 0) {
        const double a_m = fit.amplitude_px / px_per_m, gamma = vision::drive_gamma(a_m, fit.frequency_hz);
        attrs.push_back({"px_per_m", px_per_m});
        attrs.push_back({"amplitude_m", a_m});
        attrs.push_back({"gamma", gamma});
        attrs.push_back({"gamma_definition", cr("4 pi^2 amplitude_m frequency_hz^2 / 9.81 m/s^2")});
        std::snprintf(buf, sizeof buf, ", A = %.4g mm, Gamma = %.4g", 1e3 * a_m, gamma);
        line += buf;
      }
    }
  }
  h5.set_attrs("/base", attrs);
  h5.close();
  out.commit();
  std::fprintf(stdout, "%s -> %s\n", line.c_str(), o.output.c_str());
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
