// shakelab profile MOVIE --strip-y A:B -o prof.h5: strip-averaged intensity
// profiles I(x, t), their time mean and standard deviation, and pictures.
// shakelab profile --overlay a.h5 b.h5 --labels ... -o fig.png: overlay means.
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "common.hpp"
#include "guard.hpp"
#include "frame_loop.hpp"
#include "shakelab/vision/base_io.hpp"
#include "shakelab/vision/binarize.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/tools/interrupt.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/tools/plot.hpp"
#include "shakelab/vision/profile.hpp"
#include "shakelab/vision/profile_io.hpp"
#include "shakelab/tools/progress.hpp"

namespace shakelab::tools {
namespace {

struct ProfileOpts {
  InputOptions in;
  std::string strip_y;
  vision::StripInDiameters strip_d;
  double base_y = std::nan("");
  std::string output, csv, plot, spacetime;
  bool no_pictures = false;
  bool binary = false;
  vision::BinarizeOptions bin;
  std::string method = "otsu";
  int background_frames = 0;
  std::vector<std::string> overlay, labels;
  std::string title;
  bool follow_base = false;  // strip moves with the base detected in each frame (issue 13)
};

constexpr int kMaxSpaceTimeRows = 2000;

Series mean_series(const std::vector<float>& x, const std::vector<float>& mean,
                           const std::vector<float>& sd, double scale, std::string label) {
  Series s;
  s.label = std::move(label);
  for (std::size_t i = 0; i < mean.size(); ++i) {
    s.x.push_back(x[i] / scale);
    s.y.push_back(mean[i]);
    // Solid fractions and intensities (fraction of full scale) lie in [0, 1]; a band
    // beyond it would show impossible values (issue 13).
    s.band_low.push_back(std::max(0.0f, mean[i] - sd[i]));
    s.band_high.push_back(std::min(1.0f, mean[i] + sd[i]));
  }
  return s;
}

void run_overlay(const ProfileOpts& o) {
  if (o.output.empty()) throw Error("--overlay needs -o FIGURE.png");
  if (!o.labels.empty() && o.labels.size() != o.overlay.size())
    throw Error("--labels: " + std::to_string(o.labels.size()) + " labels for " +
                std::to_string(o.overlay.size()) + " --overlay files");
  LinePlot plot;
  plot.title = o.title.empty() ? "Time-averaged strip intensity profiles" : o.title;
  plot.y_label = "mean strip intensity (fraction of full scale)";
  bool all_d = true, all_binary = true;
  std::vector<std::tuple<std::vector<float>, std::vector<float>, std::vector<float>, double>> data;
  for (const auto& path : o.overlay) {
    vision::ProfileFile pf;
    try {
      pf = vision::read_profile(path);
    } catch (const Error& e) {
      const std::string m = e.what();
      throw Error(m.rfind('\'', 0) == 0 ? "--overlay " + m : m);
    }
    if (!pf.binarized) all_binary = false;
    if (!(pf.particle_diameter_px > 0)) all_d = false;
    data.emplace_back(std::move(pf.x_px), std::move(pf.mean), std::move(pf.std), pf.particle_diameter_px);
  }
  plot.x_label = all_d ? "x (particle diameters)" : "x (px)";
  if (all_binary) plot.y_label = "solid fraction in strip";
  for (std::size_t i = 0; i < data.size(); ++i) {
    const auto& [x, m, s, d] = data[i];
    plot.series.push_back(mean_series(x, m, s, all_d ? d : 1.0, o.labels.empty() ? o.overlay[i] : o.labels[i]));
  }
  write_png(o.output, render(plot));
  std::fprintf(stderr, "profile: overlay of %zu profiles -> %s\n", data.size(), o.output.c_str());
}

// The strip, in rows of the delivered (ROI) frames, and the option that gave it.
vision::Strip profile_strip(const ProfileOpts& o, int image_height) {
  vision::Strip strip;
  std::string option;
  const bool by_d = !std::isnan(o.base_y) || o.follow_base;
  if (o.follow_base && (!o.strip_y.empty() || !std::isnan(o.base_y)))
    throw Error("--follow-base places the strip in diameters above the base found in each frame: give "
                "--strip-center-d/--strip-height-d, not --strip-y or --base-y");
  if (!o.strip_y.empty() && by_d)
    throw Error("give the strip either as --strip-y or as --base-y with diameters, not both");
  if (!o.strip_y.empty()) {
    const auto [a, b] = vision::parse_int_interval(o.strip_y, "--strip-y");
    strip = {a, b};
    option = "--strip-y " + o.strip_y;
  } else if (by_d) {
    if (!(o.strip_d.diameter_px > 0))
      throw Error(std::string(o.follow_base ? "--follow-base" : "--base-y") +
                  " needs --particle-diameter-px (the particle diameter in pixels)");
    if (o.follow_base) return vision::to_pixels(o.strip_d);  // placed per frame
    vision::StripInDiameters sd = o.strip_d;
    sd.base_row = o.base_y;
    strip = vision::to_pixels(sd);
    option = "--base-y/--strip-center-d/--strip-height-d";
  } else {
    throw Error("no strip given: use --strip-y A:B (rows) or --base-y ROW --particle-diameter-px D "
                "[--strip-center-d 1 --strip-height-d 2]");
  }
  vision::check_strip(strip, image_height, option);
  return strip;
}

vision::Attrs profile_attrs(const ProfileOpts& o, const vision::Strip& strip, const vision::FrameSource& src,
                            const LoopResult& r) {
  vision::Attrs attrs{{"follow_base", std::int64_t{o.follow_base ? 1 : 0}},
                      {"strip_row_begin", std::int64_t{strip.row_begin}},
                      {"strip_row_end", std::int64_t{strip.row_end}},
                      {"strip_rows_note", std::string("rows [begin, end) of the (ROI) frame, rows grow downward")},
                      {"source_file", src.info().path},
                      {"fps", src.fps()},
                      {"frames", std::int64_t{r.items}},
                      {"frames_lost", std::int64_t{src.frames_lost()}},
                      {"complete", std::int64_t{r.complete ? 1 : 0}},
                      {"input", std::string(o.binary ? "binarized frames" : "raw frames")},
                      {"background_frames", std::int64_t{o.background_frames}},
                      {"roi", o.in.roi.empty() ? std::string("full frame") : o.in.roi}};
  if (o.binary) attrs.push_back({"threshold", std::string(vision::to_string(o.bin.method))});
  if (o.strip_d.diameter_px > 0) {
    attrs.push_back({"particle_diameter_px", o.strip_d.diameter_px});
    if (!std::isnan(o.base_y) || o.follow_base) {
      if (!o.follow_base) attrs.push_back({"base_y_px", o.base_y});
      attrs.push_back({"strip_center_d", o.strip_d.center_d});
      attrs.push_back({"strip_height_d", o.strip_d.height_d});
    }
  }
  return attrs;
}

void write_spacetime_png(const std::string& path, const vision::SpaceTimeBins& st, const vision::ProfileWriter& pw,
                         double fps, double xs, const std::string& xl) {
  Heatmap m;
  m.rows = st.rows();
  m.cols = st.width();
  m.values = st.values();
  m.x_min = 0;
  m.x_max = st.width() / xs;
  const bool have_t = fps > 0;
  m.y_min = have_t ? pw.time_s().front() : static_cast<double>(pw.frame_index().front());
  m.y_max = have_t ? pw.time_s().back() : static_cast<double>(pw.frame_index().back());
  m.y_down = true;
  m.title = "Space-time diagram of the strip intensity";
  m.x_label = xl;
  m.y_label = have_t ? "time (s), downward" : "frame, downward";
  m.value_label = "intensity";
  m.colormap = cv::COLORMAP_BONE;
  write_png(path, render(m));
}

void run_profile(ProfileOpts o) {
  if (o.output.empty()) throw Error("-o/--output is required (an .h5 file)");
  o.bin.method = vision::parse_threshold_method(o.method);
  o.bin.validate();
  auto src = vision::prefetch(open_input(o.in));
  const vision::Strip strip0 = profile_strip(o, src->height());
  std::optional<vision::Image<std::uint16_t>> background;
  if (o.background_frames > 0) background = median_background(o.in, o.background_frames, o.in.quiet);

  const int w = src->width();
  const double d_px = o.strip_d.diameter_px;
  vision::OutputFile out(o.output);
  vision::H5Writer h5(out.temp_path().string());
  h5.write_provenance(provenance_for(*src));
  vision::ProfileWriter pw(h5, w, d_px);
  const std::int64_t expected = src->selected_count();
  vision::SpaceTimeBins st(expected, w, kMaxSpaceTimeRows);
  std::vector<float> row(static_cast<std::size_t>(w));
  vision::FrameBinarizer binarizer(o.bin, std::move(background));
  vision::BaseSeriesBuilder base({});
  vision::Strip strip = strip0;
  const LoopResult r = for_each_frame(*src, {"profile", expected, "frames", o.in.quiet}, [&](const vision::Frame& f) {
    if (o.follow_base) {  // the strip in the container's frame: diameters above this frame's base
      vision::StripInDiameters sd = o.strip_d;
      base.add(f, std::nan(""));
      sd.base_row = base.series().row_px.back();
      if (!std::isfinite(sd.base_row))
        throw Error("--follow-base: frame " + std::to_string(f.index) + " of '" + o.in.path +
                    "': " + base.series().first_failure_reason);
      strip = vision::to_pixels(sd);
      vision::check_strip(strip, f.height(), "--follow-base/--strip-center-d/--strip-height-d");
    }
    if (o.binary)
      vision::strip_profile(binarizer.binarize(f).view(), strip, 1.0f / 255.0f, row.data());
    else
      vision::strip_profile(binarizer.prepare(f), strip, static_cast<float>(1.0 / f.max_level()), row.data());
    pw.append(row.data(), f.index, f.time_s);
    st.add(row.data());
    return true;
  });
  require_frames(r.items, o.in.path);
  if (o.follow_base) pw.set_base_rows(base.series().row_px);
  pw.finish(profile_attrs(o, strip, *src, r));
  h5.close();
  commit_or_keep(out, r, "profile", "frames");

  // Pictures and CSV next to the HDF5 file unless named or switched off.
  const std::string csv = !o.csv.empty() ? o.csv : (o.no_pictures ? "" : side_output_path("profile", "--csv", o.output));
  const std::string plot = !o.plot.empty() ? o.plot : (o.no_pictures ? "" : side_output_path("profile", "--plot", o.output));
  const std::string spacetime = !o.spacetime.empty() ? o.spacetime : (o.no_pictures ? "" : side_output_path("profile", "--spacetime", o.output));
  const auto mean = pw.statistics().mean(), sd = pw.statistics().std_dev();
  const auto x_px = pw.x_px();
  if (!csv.empty()) vision::write_profile_csv(csv, x_px, d_px, mean, sd, command_line());
  const double xs = d_px > 0 ? d_px : 1.0;
  const std::string xl = d_px > 0 ? "x (particle diameters)" : "x (px)";
  if (!plot.empty()) {
    LinePlot p;
    p.title = o.title.empty() ? "Strip intensity profile, rows " + std::to_string(strip.row_begin) + "-" +
                                    std::to_string(strip.row_end) + " (" + std::to_string(r.items) +
                                    " frames; band: +/- 1 s.d.)"
                              : o.title;
    p.x_label = xl;
    p.y_label = o.binary ? "solid fraction in strip" : "mean intensity (fraction of full scale)";
    p.series.push_back(mean_series(x_px, mean, sd, xs, "time mean"));
    write_png(plot, render(p));
  }
  if (!spacetime.empty()) write_spacetime_png(spacetime, st, pw, src->fps(), xs, xl);
  std::fprintf(stderr, "profile: %lld frames, strip rows %d:%d -> %s", static_cast<long long>(r.items), strip.row_begin,
               strip.row_end, o.output.c_str());
  if (!csv.empty()) std::fprintf(stderr, ", %s", csv.c_str());
  if (!plot.empty()) std::fprintf(stderr, ", %s", plot.c_str());
  if (!spacetime.empty()) std::fprintf(stderr, ", %s", spacetime.c_str());
  std::fprintf(stderr, "\n");
  if (src->frames_lost() > 0)
    std::fprintf(stderr, "profile: warning: %lld frames lost to truncation\n", static_cast<long long>(src->frames_lost()));
}

}  // namespace

void add_profile_command(CLI::App& app) {
  auto o = std::make_shared<ProfileOpts>();
  auto* cmd = app.add_subcommand("profile",
                                 "Strip-averaged intensity profiles I(x,t), their mean and s.d., CSV and pictures;\n"
                                 "or --overlay several profile files on one plot");
  add_input_options(cmd, o->in, /*positional_optional=*/true);
  cmd->add_option("-o,--output", o->output, "Output HDF5 file (or the PNG figure with --overlay)");
  cmd->add_option("--strip-y", o->strip_y, "Strip rows A:B in pixels (B exclusive, rows grow downward)");
  cmd->add_option("--particle-diameter-px", o->strip_d.diameter_px, "Particle diameter in px (gives x in diameters)");
  cmd->add_option("--base-y", o->base_y, "Image row of the container base (for a strip given in diameters)");
  cmd->add_flag("--follow-base", o->follow_base,
                "Place the strip (--strip-center-d/--strip-height-d) above the base detected in each frame, so it "
                "moves with the container (docs/base.md)");
  cmd->add_option("--strip-center-d", o->strip_d.center_d, "Strip centre, diameters above the base")->capture_default_str();
  cmd->add_option("--strip-height-d", o->strip_d.height_d, "Strip height in diameters")->capture_default_str();
  cmd->add_option("--csv", o->csv, "Mean profile CSV (default: OUTPUT_mean.csv)");
  cmd->add_option("--plot", o->plot, "Mean profile PNG (default: OUTPUT_mean.png)");
  cmd->add_option("--spacetime", o->spacetime, "Space-time diagram PNG, x across, time down (default: OUTPUT_spacetime.png)");
  cmd->add_flag("--no-pictures", o->no_pictures, "Write only the HDF5 file (and files named explicitly)");
  cmd->add_option("--title", o->title, "Figure title");
  cmd->add_flag("--binarize", o->binary, "Profile binary images (solid fraction) instead of raw intensity");
  cmd->add_option("--background", o->background_frames, "Subtract the median of N frames first; 0 = off")
      ->capture_default_str();
  add_binarize_options(cmd, o->bin, o->method);
  cmd->add_option("--overlay", o->overlay, "Profile .h5 files to overlay on one figure (no MOVIE)");
  cmd->add_option("--labels", o->labels, "One legend label per --overlay file");
  cmd->callback([o] {
    if (!o->overlay.empty()) {
      if (!o->in.path.empty()) throw Error("give either MOVIE or --overlay files, not both");
      run_overlay(*o);
    } else {
      run_profile(*o);
    }
  });
}

}  // namespace shakelab::tools
