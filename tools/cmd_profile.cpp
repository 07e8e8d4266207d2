// shakelab profile MOVIE --strip-y A:B -o prof.h5: strip-averaged intensity
// profiles I(x, t), their time mean and standard deviation, and pictures.
// shakelab profile --overlay a.h5 b.h5 --labels ... -o fig.png: overlay means.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "common.hpp"
#include "shakelab/vision/base.hpp"
#include "shakelab/vision/binarize.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/interrupt.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/vision/plot.hpp"
#include "shakelab/vision/profile.hpp"
#include "shakelab/vision/progress.hpp"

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

void write_csv(const std::string& path, const std::vector<float>& x_px, double diameter_px,
               const std::vector<float>& mean, const std::vector<float>& sd) {
  vision::OutputFile out(path);
  {
    std::ofstream f(out.temp_path());
    if (!f) throw Error("cannot create '" + path + "'");
    f << "# shakelab " << vision::shakelab_version() << " strip-averaged intensity profile\n";
    f << "# " << command_line() << "\n";
    f << (diameter_px > 0 ? "x_px,x_d,mean,std\n" : "x_px,mean,std\n");
    for (std::size_t i = 0; i < mean.size(); ++i) {
      f << x_px[i] << ',';
      if (diameter_px > 0) f << x_px[i] / diameter_px << ',';
      f << mean[i] << ',' << sd[i] << '\n';
    }
    if (!f) throw Error("cannot write '" + path + "'");
  }
  out.commit();
}

vision::Series mean_series(const std::vector<float>& x, const std::vector<float>& mean,
                           const std::vector<float>& sd, double scale, std::string label) {
  vision::Series s;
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
  vision::LinePlot plot;
  plot.title = o.title.empty() ? "Time-averaged strip intensity profiles" : o.title;
  plot.y_label = "mean strip intensity (fraction of full scale)";
  bool all_d = true, all_binary = true;
  std::vector<std::tuple<std::vector<float>, std::vector<float>, std::vector<float>, double>> data;
  for (const auto& path : o.overlay) {
    vision::H5Reader r(path);
    if (!r.exists("/profile/mean"))
      throw Error("--overlay '" + path + "' is not a shakelab profile file (no /profile/mean)");
    if (!r.has_attr("/profile", "input") || r.attr_string("/profile", "input") != "binarized frames") all_binary = false;
    const double d = r.has_attr("/profile", "particle_diameter_px") ? r.attr_double("/profile", "particle_diameter_px") : 0.0;
    if (!(d > 0)) all_d = false;
    data.emplace_back(r.read<float>("/profile/x_px"), r.read<float>("/profile/mean"), r.read<float>("/profile/std"), d);
  }
  plot.x_label = all_d ? "x (particle diameters)" : "x (px)";
  if (all_binary) plot.y_label = "solid fraction in strip";
  for (std::size_t i = 0; i < data.size(); ++i) {
    const auto& [x, m, s, d] = data[i];
    plot.series.push_back(mean_series(x, m, s, all_d ? d : 1.0, o.labels.empty() ? o.overlay[i] : o.labels[i]));
  }
  vision::write_png(o.output, vision::render(plot));
  std::fprintf(stderr, "profile: overlay of %zu profiles -> %s\n", data.size(), o.output.c_str());
}

void run_profile(ProfileOpts o) {
  if (o.output.empty()) throw Error("-o/--output is required (an .h5 file)");
  o.bin.method = vision::parse_threshold_method(o.method);
  o.bin.validate();
  auto src = vision::prefetch(open_input(o.in));
  // The strip: rows of the delivered (ROI) frames.
  vision::Strip strip;
  std::string strip_option;
  const bool by_d = !std::isnan(o.base_y) || o.follow_base;
  if (o.follow_base && (!o.strip_y.empty() || !std::isnan(o.base_y)))
    throw Error("--follow-base places the strip in diameters above the base found in each frame: give "
                "--strip-center-d/--strip-height-d, not --strip-y or --base-y");
  if (!o.strip_y.empty() && by_d)
    throw Error("give the strip either as --strip-y or as --base-y with diameters, not both");
  if (!o.strip_y.empty()) {
    const auto [a, b] = vision::parse_int_interval(o.strip_y, "--strip-y");
    strip = {a, b};
    strip_option = "--strip-y " + o.strip_y;
  } else if (by_d) {
    if (!(o.strip_d.diameter_px > 0))
      throw Error(std::string(o.follow_base ? "--follow-base" : "--base-y") +
                  " needs --particle-diameter-px (the particle diameter in pixels)");
    vision::StripInDiameters sd = o.strip_d;
    sd.base_row = o.follow_base ? src->height() : o.base_y;  // follow: set per frame
    strip = vision::to_pixels(sd);
    strip_option = o.follow_base ? "--follow-base/--strip-center-d/--strip-height-d"
                                 : "--base-y/--strip-center-d/--strip-height-d";
  } else {
    throw Error("no strip given: use --strip-y A:B (rows) or --base-y ROW --particle-diameter-px D "
                "[--strip-center-d 1 --strip-height-d 2]");
  }
  if (!o.follow_base) vision::check_strip(strip, src->height(), strip_option);
  std::optional<vision::Image<std::uint16_t>> background;
  if (o.background_frames > 0) background = median_background(o.in, o.background_frames, o.in.quiet);

  const int w = src->width();
  const double d_px = o.strip_d.diameter_px;
  vision::OutputFile out(o.output);
  vision::H5Writer h5(out.temp_path().string());
  h5.write_provenance(provenance_for(*src));
  vision::H5Appender<float> intensity(
      h5, "/profile/intensity", {static_cast<hsize_t>(w)},
      {{"units", std::string("fraction of full scale (0..1)")},
       {"axes", std::string("frame, column x (px, right)")}});
  std::vector<std::int64_t> frame_index;
  std::vector<double> time_s;
  vision::ProfileStatistics stats(w);
  std::vector<float> row(static_cast<std::size_t>(w));
  const std::int64_t expected = src->selected_count();
  const int st_rows = static_cast<int>(std::min<std::int64_t>(expected, kMaxSpaceTimeRows));
  std::vector<float> st(static_cast<std::size_t>(std::max(st_rows, 1)) * w, 0.0f);
  std::vector<int> st_count(static_cast<std::size_t>(std::max(st_rows, 1)), 0);

  vision::Progress bar("profile", expected, "frames", o.in.quiet);
  vision::FrameBinarizer binarizer(o.bin, std::move(background));
  vision::Frame f;
  bool interrupted = false;
  std::int64_t n = 0;
  vision::Image<float> base_img;
  vision::Walls walls;
  std::vector<double> base_rows;
  try {
    while (src->next(f)) {
      if (o.follow_base) {
        // The strip in the container's frame: diameters above this frame's base.
        base_img.resize(f.width(), f.height());
        for (int y = 0; y < f.height(); ++y)
          for (int x = 0; x < f.width(); ++x) base_img(x, y) = static_cast<float>(f.pixels(x, y) / f.max_level());
        if (n == 0) walls = vision::detect_walls(base_img.view());
        const auto b = vision::detect_base(base_img.view(), walls, {});
        if (!b.found) throw Error("--follow-base: frame " + std::to_string(f.index) + " of '" + o.in.path + "': " + b.reason);
        vision::StripInDiameters sd = o.strip_d;
        sd.base_row = b.row_px;
        strip = vision::to_pixels(sd);
        vision::check_strip(strip, src->height(), strip_option);
        base_rows.push_back(b.row_px);
      }
      if (o.binary)
        vision::strip_profile(binarizer.binarize(f).view(), strip, 1.0f / 255.0f, row.data());
      else
        vision::strip_profile(binarizer.prepare(f), strip, static_cast<float>(1.0 / f.max_level()), row.data());
      intensity.append(row.data());
      stats.add(row.data());
      frame_index.push_back(f.index);
      time_s.push_back(f.time_s);
      if (st_rows > 0) {
        const int r = static_cast<int>(std::min<std::int64_t>(n * st_rows / std::max<std::int64_t>(expected, 1), st_rows - 1));
        for (int x = 0; x < w; ++x) st[static_cast<std::size_t>(r) * w + x] += row[static_cast<std::size_t>(x)];
        ++st_count[static_cast<std::size_t>(r)];
      }
      bar.update(++n);
      vision::throw_if_interrupted();
    }
  } catch (const Interrupted&) {
    interrupted = true;
  }
  bar.finish();
  if (n == 0) throw Error("'" + o.in.path + "': the frame range selects no frames");

  std::vector<float> x_px(static_cast<std::size_t>(w));
  for (int x = 0; x < w; ++x) x_px[static_cast<std::size_t>(x)] = static_cast<float>(x) + 0.5f;  // column centres
  const auto mean = stats.mean();
  const auto sd = stats.std_dev();
  h5.write("/profile/mean", mean, {{"units", std::string("fraction of full scale (0..1)")}});
  h5.write("/profile/std", sd, {{"units", std::string("fraction of full scale (0..1)")},
                                {"definition", std::string("population standard deviation over frames")}});
  h5.write("/profile/x_px", x_px, {{"units", std::string("px")}, {"definition", std::string("column centre, x right")}});
  if (d_px > 0) {
    std::vector<float> x_d(x_px);
    for (auto& v : x_d) v = static_cast<float>(v / d_px);
    h5.write("/profile/x_d", x_d, {{"units", std::string("particle diameters")}});
  }
  h5.write("/profile/frame_index", frame_index, {{"units", std::string("frame number in source")}});
  h5.write("/profile/time_s", time_s, {{"units", std::string("s")}, {"definition", std::string("frame_index / fps (0 if fps unknown)")}});
  if (o.follow_base)
    h5.write("/profile/base_row_px", base_rows,
             {{"units", std::string("px")},
              {"definition", std::string("base plate row detected in each frame (docs/base.md); the strip is placed "
                                         "strip_center_d above it")}});
  vision::Attrs attrs{{"follow_base", std::int64_t{o.follow_base ? 1 : 0}},
                      {"strip_row_begin", std::int64_t{strip.row_begin}},
                      {"strip_row_end", std::int64_t{strip.row_end}},
                      {"strip_rows_note", std::string("rows [begin, end) of the (ROI) frame, rows grow downward")},
                      {"source_file", src->info().path},
                      {"fps", src->fps()},
                      {"frames", std::int64_t{n}},
                      {"frames_lost", std::int64_t{src->frames_lost()}},
                      {"complete", std::int64_t{interrupted ? 0 : 1}},
                      {"input", std::string(o.binary ? "binarized frames" : "raw frames")},
                      {"background_frames", std::int64_t{o.background_frames}},
                      {"roi", o.in.roi.empty() ? std::string("full frame") : o.in.roi}};
  if (o.binary) attrs.push_back({"threshold", std::string(vision::to_string(o.bin.method))});
  if (d_px > 0) {
    attrs.push_back({"particle_diameter_px", d_px});
    if (by_d) {
      if (!o.follow_base) attrs.push_back({"base_y_px", o.base_y});
      attrs.push_back({"strip_center_d", o.strip_d.center_d});
      attrs.push_back({"strip_height_d", o.strip_d.height_d});
    }
  }
  h5.set_attrs("/profile", attrs);
  h5.close();
  if (interrupted) {
    out.keep_partial();
    std::fprintf(stderr, "profile: interrupted after %lld frames; kept as %s (attribute complete=0)\n",
                 static_cast<long long>(n), out.temp_path().c_str());
    throw Interrupted();
  }
  out.commit();

  // Pictures and CSV next to the HDF5 file unless named or switched off.
  const std::string csv = !o.csv.empty() ? o.csv : (o.no_pictures ? "" : sibling(o.output, "_mean.csv"));
  const std::string plot = !o.plot.empty() ? o.plot : (o.no_pictures ? "" : sibling(o.output, "_mean.png"));
  const std::string spacetime = !o.spacetime.empty() ? o.spacetime : (o.no_pictures ? "" : sibling(o.output, "_spacetime.png"));
  if (!csv.empty()) write_csv(csv, x_px, d_px, mean, sd);
  const double xs = d_px > 0 ? d_px : 1.0;
  const std::string xl = d_px > 0 ? "x (particle diameters)" : "x (px)";
  if (!plot.empty()) {
    vision::LinePlot p;
    p.title = o.title.empty() ? "Strip intensity profile, rows " + std::to_string(strip.row_begin) + "-" +
                                    std::to_string(strip.row_end) + " (" + std::to_string(n) + " frames; band: +/- 1 s.d.)"
                              : o.title;
    p.x_label = xl;
    p.y_label = o.binary ? "solid fraction in strip" : "mean intensity (fraction of full scale)";
    p.series.push_back(mean_series(x_px, mean, sd, xs, "time mean"));
    vision::write_png(plot, vision::render(p));
  }
  if (!spacetime.empty()) {
    vision::Heatmap m;
    m.rows = st_rows;
    m.cols = w;
    m.values.resize(static_cast<std::size_t>(st_rows) * w);
    for (int r = 0; r < st_rows; ++r)
      for (int x = 0; x < w; ++x) {
        const int c = st_count[static_cast<std::size_t>(r)];
        m.values[static_cast<std::size_t>(r) * w + x] = c ? st[static_cast<std::size_t>(r) * w + x] / c : NAN;
      }
    m.x_min = 0;
    m.x_max = w / xs;
    const bool have_t = src->fps() > 0;
    m.y_min = have_t ? time_s.front() : static_cast<double>(frame_index.front());
    m.y_max = have_t ? time_s.back() : static_cast<double>(frame_index.back());
    m.y_down = true;
    m.title = "Space-time diagram of the strip intensity";
    m.x_label = xl;
    m.y_label = have_t ? "time (s), downward" : "frame, downward";
    m.value_label = "intensity";
    m.colormap = cv::COLORMAP_BONE;
    vision::write_png(spacetime, vision::render(m));
  }
  std::fprintf(stderr, "profile: %lld frames, strip rows %d:%d -> %s", static_cast<long long>(n), strip.row_begin,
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
