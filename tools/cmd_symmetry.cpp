// shakelab symmetry MOVIE --fps 1000 --shake-hz 27.3 -o sym.h5 --plot sym.png:
// where along the cell the bed moves with period 1, period 2 (f/2), asynchronously
// or not at all; per-column measures, segments, a summary line and pictures.
// Without --shake-hz a first pass estimates the drive frequency and a second pass
// analyses with it (the input is opened twice through open_input).
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "common.hpp"
#include "guard.hpp"
#include "frame_loop.hpp"
#include "shakelab/sim/particle_symmetry.hpp"
#include "shakelab/vision/base_io.hpp"
#include "shakelab/vision/drive_frequency.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/tools/interrupt.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/tools/plot.hpp"
#include "shakelab/tools/progress.hpp"
#include "shakelab/vision/symmetry.hpp"
#include "shakelab/vision/symmetry_bed_io.hpp"
#include "shakelab/vision/symmetry_io.hpp"

namespace shakelab::tools {
namespace {

struct SymmetryOpts {
  InputOptions in;
  vision::SymmetryOptions sym;
  double column_d = 0;
  double diameter_px = 0;
  std::string rows, strip_y, method = "otsu";
  std::string output, plot;
  bool no_pictures = false;
  double bed_window_d = 5;    // bed signals gathered over this width (diameters)
  double truth_window_d = 5;  // particle truth window (diameters)
  bool two_sided = false, one_sided = false;
  bool follow_base = false;  // movies: the container frame from the base detected in each frame
  BedWeightOptions bed_weight;  // --bed-weight, --cell-depth-d (SymmetryOptions::bed_line_density)
};

cv::Scalar class_color(vision::TemporalClass c) {
  using C = vision::TemporalClass;
  switch (c) {
    case C::kPeriod2: return palette(1);       // vermillion
    case C::kPeriod1: return palette(2);       // bluish green
    case C::kAsynchronous: return palette(0);  // blue
    case C::kStatic: return {150, 150, 150};
    default: return {235, 235, 235};
  }
}

// A strip under a heat map, aligned with its data box: each column's class colour,
// and a legend.
cv::Mat class_bar(const vision::SymmetryResult& r, int width_px, int image_width, const cv::Rect& box) {
  cv::Mat img(64, width_px, CV_8UC3, cv::Scalar(255, 255, 255));
  const double scale = static_cast<double>(box.width) / image_width;
  for (const auto& c : r.columns) {
    const int x0 = box.x + static_cast<int>(std::lround(c.begin_px * scale));
    const int x1 = box.x + static_cast<int>(std::lround(c.end_px * scale));
    cv::rectangle(img, cv::Rect(x0, 4, std::max(1, x1 - x0), 22), class_color(c.cls), cv::FILLED);
  }
  cv::rectangle(img, cv::Rect(box.x, 4, box.width, 22), cv::Scalar(30, 30, 30), 1);
  cv::putText(img, "class", {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(30, 30, 30), 1, cv::LINE_AA);
  int x = box.x;
  using C = vision::TemporalClass;
  for (C c : {C::kPeriod2, C::kPeriod1, C::kAsynchronous, C::kStatic, C::kUndetermined}) {
    cv::rectangle(img, cv::Rect(x, 38, 16, 16), class_color(c), cv::FILLED);
    cv::rectangle(img, cv::Rect(x, 38, 16, 16), cv::Scalar(30, 30, 30), 1);
    cv::putText(img, vision::to_string(c), {x + 22, 51}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(30, 30, 30), 1,
                cv::LINE_AA);
    x += 150;
  }
  return img;
}

// Short maps (few frames or few frequency bins) are stretched by repeating rows, so
// that the rendered map is tall enough for its axis labels.
void stretch_rows(Heatmap& m, int min_rows) {
  if (m.rows <= 0 || m.rows >= min_rows) return;
  const int k = (min_rows + m.rows - 1) / m.rows;
  std::vector<float> v(static_cast<std::size_t>(m.rows) * k * m.cols);
  for (int r = 0; r < m.rows * k; ++r)
    std::copy_n(m.values.begin() + static_cast<std::ptrdiff_t>(r / k) * m.cols, m.cols,
                v.begin() + static_cast<std::ptrdiff_t>(r) * m.cols);
  m.values = std::move(v);
  m.rows *= k;
}

void write_picture(const std::string& path, const vision::SymmetryResult& r, const vision::ColumnSignals& sig,
                   int image_width, double d_px, const std::string& summary) {
  const double xs = d_px > 0 ? d_px : 1.0;
  const std::string xl = d_px > 0 ? "x (particle diameters)" : "x (px)";
  const int cols = sig.columns;
  // The signal shown: the deciding one in the container frame (the bed's centre of
  // mass), else the lab-frame surface height.
  const std::vector<float>& shown_sig = r.container_frame ? sig.bed_com_px : sig.surface_px;
  // Space-time diagram of the surface height over the first ~8 periods at the full
  // frame rate (longer spans would be averaged away by the picture's resolution).
  const std::int64_t shown = std::min<std::int64_t>(
      sig.frames, std::max<std::int64_t>(200, r.frames_per_period > 0 ? std::lround(8 * r.frames_per_period) : 200));
  // Maps have one value per pixel column (each column's value spread over its
  // extent), so that narrow cells still give a readable picture.
  std::vector<int> col_of(static_cast<std::size_t>(image_width), 0);
  for (std::size_t c = 0; c < r.columns.size(); ++c)
    for (int x = r.columns[c].begin_px; x < r.columns[c].end_px; ++x) col_of[static_cast<std::size_t>(x)] = static_cast<int>(c);
  Heatmap st;
  st.rows = static_cast<int>(shown);
  st.cols = image_width;
  st.values.resize(static_cast<std::size_t>(shown) * image_width);
  // Each column's height minus its mean, over its s.d. (over the frames shown): a
  // gas's large excursions would otherwise swamp the colour scale of a bed's wave.
  std::vector<double> mean(static_cast<std::size_t>(cols), 0.0), sd(static_cast<std::size_t>(cols), 0.0);
  for (std::int64_t t = 0; t < shown; ++t)
    for (int c = 0; c < cols; ++c) mean[c] += shown_sig[static_cast<std::size_t>(t) * cols + c] / double(shown);
  for (std::int64_t t = 0; t < shown; ++t)
    for (int c = 0; c < cols; ++c) {
      const double d = shown_sig[static_cast<std::size_t>(t) * cols + c] - mean[c];
      sd[c] += d * d / double(shown);
    }
  for (auto& v : sd) v = std::sqrt(v) > 1e-6 ? std::sqrt(v) : 1.0;
  for (std::int64_t t = 0; t < shown; ++t)
    for (int x = 0; x < image_width; ++x) {
      const int c = col_of[x];
      st.values[static_cast<std::size_t>(t) * image_width + x] =
          static_cast<float>((shown_sig[static_cast<std::size_t>(t) * cols + c] - mean[c]) / sd[c]);
    }
  st.value_limits = std::make_pair(-2.0, 2.0);
  st.colormap = cv::COLORMAP_TWILIGHT_SHIFTED;
  st.x_min = 0;
  st.x_max = image_width / xs;
  st.y_min = 0;
  st.y_max = r.fps > 0 ? shown / r.fps : static_cast<double>(shown);
  st.y_down = true;
  st.title = std::string(r.container_frame ? "Bed centre-of-mass height above the base" : "Bed-surface height") +
             " per column, standardised, space-time (first " + std::to_string(shown) + " frames)";
  st.x_label = xl;
  st.y_label = "time (s), downward";
  st.value_label = "(height - mean) / s.d.";
  st.max_height_px = 700;
  stretch_rows(st, 80);
  cv::Mat top = render(st);
  cv::Mat bar = class_bar(r, top.cols, image_width, heatmap_data_box(st));
  std::vector<cv::Mat> parts{top, bar};
  if (!r.frequency_hz.empty()) {
    Heatmap sp;
    sp.rows = static_cast<int>(r.frequency_hz.size());
    sp.cols = image_width;
    sp.values.resize(static_cast<std::size_t>(sp.rows) * image_width);
    // Stored [column][bin]; the map wants [row = bin][pixel column], log scale.
    for (int b = 0; b < sp.rows; ++b)
      for (int x = 0; x < image_width; ++x)
        sp.values[static_cast<std::size_t>(b) * image_width + x] =
            std::log10(std::max(r.spectrum[static_cast<std::size_t>(col_of[x]) * sp.rows + b], 1e-6f));
    sp.value_limits = std::make_pair(-4.0, 0.0);
    sp.x_min = 0;
    sp.x_max = image_width / xs;
    const double bin = r.frequency_hz.size() > 1 ? r.frequency_hz[1] : 1.0;
    // The axis starts at 0 Hz (no negative frequencies on it, issue 13); the DC bin
    // is drawn over [0, bin) instead of [-bin/2, bin/2).
    sp.y_min = 0;
    sp.y_max = r.frequency_hz.back() + 0.5 * bin;
    sp.y_down = false;
    sp.title = r.container_frame
                   ? "Power spectrum per column (bed centre of mass, surface, centre of mass, strip intensity; normalised)"
                   : "Power spectrum per column (surface, centre of mass, strip intensity; normalised)";
    sp.x_label = xl;
    sp.y_label = "frequency (Hz)";
    sp.value_label = "log10 power fraction";
    sp.colormap = cv::COLORMAP_INFERNO;
    sp.max_height_px = 600;
    stretch_rows(sp, 80);
    sp.y_markers = {{0.5 * r.shake_hz, "f/2"}, {r.shake_hz, "f"}};
    if (2 * r.shake_hz <= r.frequency_hz.back()) sp.y_markers.push_back({2 * r.shake_hz, "2f"});
    cv::Mat m = render(sp);
    if (m.cols != top.cols) {
      cv::Mat padded(m.rows, top.cols, CV_8UC3, cv::Scalar(255, 255, 255));
      m(cv::Rect(0, 0, std::min(m.cols, top.cols), m.rows)).copyTo(padded(cv::Rect(0, 0, std::min(m.cols, top.cols), m.rows)));
      m = padded;
    }
    parts.push_back(m);
  }
  cv::Mat caption(34, top.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  std::string text = summary;
  // Hershey fonts have no en dash.
  for (std::size_t p; (p = text.find("\xE2\x80\x93")) != std::string::npos;) text.replace(p, 3, "-");
  cv::putText(caption, text, {10, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(30, 30, 30), 1, cv::LINE_AA);
  parts.push_back(caption);
  cv::Mat all;
  cv::vconcat(parts, all);
  write_png(path, all);
}

// The analysis options from the command line (messages name the flags).
vision::SymmetryOptions symmetry_options(const SymmetryOpts& o) {
  if (o.output.empty()) throw Error("-o/--output is required (an .h5 file)");
  vision::SymmetryOptions so = o.sym;
  so.binarize.method = vision::parse_threshold_method(o.method);
  if (!o.rows.empty()) {
    const auto [a, b] = vision::parse_int_interval(o.rows, "--rows");
    so.region = {a, b};
  }
  if (!o.strip_y.empty()) {
    const auto [a, b] = vision::parse_int_interval(o.strip_y, "--strip-y");
    so.strip = {a, b};
  }
  return so;
}

// A simulation file gives the container frame (the base row of every snapshot, from the
// box position and the camera), the particle diameter and the particle truth.
struct SimInput {
  std::unique_ptr<sim::SimFile> file;
  sim::Camera camera;
  std::vector<double> base_rows;  // per source frame; empty for a movie
  std::vector<double> lid_rows;   // the lid's inner face, per source frame; empty for a movie
  InputOptions in;                // the input as analysed (ROI between the side walls)
  double d_px = 0;
  BedWeightChoice bed_weight;
};

SimInput prepare_input(const SymmetryOpts& o, vision::SymmetryOptions& so) {
  SimInput s;
  s.in = o.in;
  s.d_px = o.diameter_px;
  if (sim::is_simulation_file(o.in.path)) {
    s.file = std::make_unique<sim::SimFile>(o.in.path);
    s.camera = sim::make_camera(s.file->header(), o.in.render);
    const double roi_y = o.in.roi.empty() ? 0.0 : vision::parse_rect(o.in.roi, "--roi").y;
    for (double z : s.file->box_z_m()) {
      s.base_rows.push_back(s.camera.row(z) - roi_y);
      s.lid_rows.push_back(s.camera.row(z + s.file->header().box_height_m) - roi_y);
    }
    if (!(s.d_px > 0)) s.d_px = s.camera.diameter_px;
    // Steel renders darker and glass lighter than the background; steel alone is dark
    // on grey too, which the one-sided threshold (solid = lighter) would invert.
    if (!o.one_sided && !o.in.render.binary && s.file->header().n_steel > 0)
      so.two_sided = true;
    // Without --roi: the cell between the side walls (the walls are not bed).
    if (s.in.roi.empty()) {
      const auto [x0, x1] = sim::cell_columns_px(s.camera, s.file->header());
      s.in.roi = std::to_string(x0) + ",0," + std::to_string(x1 - x0) + "," + std::to_string(s.camera.height_px);
    }
  }
  if (o.two_sided) so.two_sided = true;
  s.bed_weight = choose_bed_weight(o.bed_weight, s.file ? &s.file->header() : nullptr, o.in.path);
  so.bed_line_density = s.bed_weight.line_density;
  if (o.follow_base && s.file)
    throw Error("--follow-base: '" + o.in.path + "' is a simulation file, whose base position is recorded (used already)");
  if (o.column_d > 0) {
    if (!(s.d_px > 0)) throw Error("--column-d needs --particle-diameter-px (the particle diameter in px)");
    so.column_px = std::max(1, static_cast<int>(std::lround(o.column_d * s.d_px)));
  }
  if (s.d_px > 0) {
    so.grain_px = s.d_px;
    so.bed_window_px = o.bed_window_d * s.d_px;
  }
  return s;
}

// The particle truth of a simulation input, written under /symmetry/particles; returns
// the line printed after the summary ("" for a movie).
std::string write_truth(vision::H5Writer& h5, const SymmetryOpts& o, const SimInput& s, const vision::SymmetryRun& run) {
  const vision::SymmetryResult& r = run.result;
  if (!s.file || !r.determined) return "";
  sim::ParticleSymmetryOptions po;
  po.window_d = o.truth_window_d;
  po.roi_x_px = vision::parse_rect(s.in.roi, "--roi").x;
  vision::SymmetryOptions to = run.options;
  to.shake_hz = r.shake_hz;
  const auto truth = sim::particle_symmetry(*s.file, s.camera, r.columns, run.frame_index, to, po);
  const double agree = vision::class_agreement(r, truth.result);
  sim::write_particle_symmetry(h5, "/symmetry/particles", truth, agree);
  return "particle truth: " + vision::summarize(truth.result, s.d_px) + "; image and particles agree in " +
         std::to_string(static_cast<int>(std::lround(100 * agree))) + " % of columns";
}

void run_symmetry(const SymmetryOpts& o) {
  vision::SymmetryOptions so = symmetry_options(o);
  const SimInput sim_in = prepare_input(o, so);
  auto first = vision::prefetch(open_input(sim_in.in));
  so.fps = first->fps();
  if (!(so.fps > 0))
    throw Error("'" + o.in.path + "' stores no frame rate: give the recording rate with --fps (frames/s)");
  so.validate();
  vision::OutputFile out(o.output);  // checks the directory before the long pass
  // The frame loop of each pass: progress bar and interrupt checks.
  const auto& base_rows = sim_in.base_rows;
  const auto& lid_rows = sim_in.lid_rows;
  vision::BaseSeriesBuilder detected({});  // --follow-base: the base found in each frame of the last pass
  const auto pass = [&o, &base_rows, &lid_rows, &detected](vision::FrameSource& src, vision::SymmetryAnalyzer& a,
                                                std::vector<std::int64_t>& frame_index, const std::string& label) {
    frame_index.clear();
    detected = vision::BaseSeriesBuilder({});
    return for_each_frame(src, {label, src.selected_count(), "frames", o.in.quiet}, [&](const vision::Frame& f) {
             const bool known = f.index >= 0 && f.index < static_cast<std::int64_t>(base_rows.size());
             double base_row = known ? base_rows[static_cast<std::size_t>(f.index)] : std::nan("");
             if (o.follow_base) {
               detected.add(f, std::nan(""));
               base_row = detected.series().row_px.back();  // NaN where not found: that frame is lab-frame
             }
             const double lid_row = known && !o.follow_base ? lid_rows[static_cast<std::size_t>(f.index)] : std::nan("");
             a.add(f.pixels.view(), f.bit_depth, base_row, lid_row);
             frame_index.push_back(f.index);
             return true;
           }).complete;
  };
  // --follow-base without --shake-hz: the drive is the plate's own motion (docs/base.md).
  vision::MeasuredDrive measured;
  if (o.follow_base)
    measured = [&detected, fps = so.fps]() { return vision::drive_from_base(detected.series(), fps); };
  const auto notice = [&o](const vision::SymmetryRun& run) {
    if (run.drive_source == vision::DriveSource::kMeasuredBase)
      std::fprintf(stderr, "symmetry: drive frequency measured from the base plate: %.6g Hz (%s)\n",
                   run.drive.shake_hz, run.drive.note.c_str());
    else if (run.drive_source == vision::DriveSource::kFromFile)
      std::fprintf(stderr, "symmetry: drive frequency %.6g Hz, as recorded in '%s'\n", run.options.shake_hz,
                   o.in.path.c_str());
    else
      std::fprintf(stderr, "symmetry: drive frequency estimated as %.5g Hz (%s)\n", run.drive.shake_hz,
                   run.drive.note.c_str());
  };
  // The first source is used by the first pass; a second pass opens a fresh one.
  const auto open = [&]() -> std::unique_ptr<vision::FrameSource> {
    return first ? std::move(first) : vision::prefetch(open_input(sim_in.in));
  };
  vision::SymmetryRun run = vision::run_symmetry_protocol(open, so, o.in.path, pass, notice, measured);
  const vision::SymmetryResult& r = run.result;
  const double d_px = sim_in.d_px;
  const std::string summary = vision::summarize(r, d_px);
  std::string truth_line;
  {
    vision::H5Writer h5(out.temp_path().string());
    h5.write_provenance(provenance_for(*run.source));
    vision::write_symmetry(h5, r, run.analyzer->signals(), run.frame_index, run.options,
                           {d_px, summary, run.complete, run.source->frames_lost(), run.analyzer->row_bin_px(), sim_in.in.roi});
    vision::write_bed_measures(h5, "/symmetry", r, run.analyzer->signals(), run.options, !base_rows.empty() || o.follow_base);
    write_bed_weight_attrs(h5, "/symmetry", sim_in.bed_weight);
    truth_line = write_truth(h5, o, sim_in, run);
    h5.close();
  }
  const std::string plot = !o.plot.empty() ? o.plot : (o.no_pictures ? "" : side_output_path("symmetry", "--plot", o.output));
  if (run.complete && !plot.empty()) write_picture(plot, r, run.analyzer->signals(), run.source->width(), d_px, summary);
  commit_or_keep(out, {run.analyzer->frames(), run.complete}, "symmetry", "frames");
  for (const auto& w : r.warnings) std::fprintf(stderr, "symmetry: warning: %s\n", w.c_str());
  const char* source = run.drive_source == vision::DriveSource::kEstimated      ? "estimated"
                       : run.drive_source == vision::DriveSource::kMeasuredBase ? "measured from the base"
                       : run.drive_source == vision::DriveSource::kFromFile     ? "from the file"
                       : r.shake_hz > 0                                          ? "given"
                                                                                 : "unknown";
  std::fprintf(stderr, "symmetry: %lld frames, f = %.5g Hz (%s), %.3g periods, %zu columns of %d px -> %s%s%s\n",
               static_cast<long long>(r.frames), r.shake_hz, source, r.periods, r.columns.size(), run.options.column_px,
               o.output.c_str(), plot.empty() ? "" : ", ", plot.c_str());
  std::printf("%s\n", summary.c_str());
  if (!truth_line.empty()) std::printf("%s\n", truth_line.c_str());
}

}  // namespace

void add_symmetry_command(CLI::App& app) {
  auto o = std::make_shared<SymmetryOpts>();
  auto* cmd = app.add_subcommand(
      "symmetry",
      "Temporal symmetry along the cell: per column, period-1 (in step with the drive), period-2\n"
      "(f/2 subharmonic), asynchronous or static; segments, a summary line, HDF5 and a picture");
  add_input_options(cmd, o->in);
  cmd->add_option("-o,--output", o->output, "Output HDF5 file (/symmetry/...)")->required();
  cmd->add_option("--shake-hz", o->sym.shake_hz,
                  "Drive frequency f in Hz; default: with --follow-base the base plate's measured motion, else "
                  "estimated from the cell-averaged signals")
      ->check(CLI::PositiveNumber);
  auto* col_px = cmd->add_option("--column-px", o->sym.column_px, "Column width in px")
                     ->capture_default_str()->check(CLI::Range(1, 100000));
  cmd->add_option("--column-d", o->column_d, "Column width in particle diameters (needs --particle-diameter-px)")
      ->check(CLI::PositiveNumber)->excludes(col_px);
  cmd->add_option("--particle-diameter-px", o->diameter_px, "Particle diameter in px (gives extents in diameters)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--row-bin-px", o->sym.row_bin_px, "Block height for the similarity in px (0 = column width, taller if the ring buffer would exceed 64 MiB)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_option("--rows", o->rows, "Rows A:B analysed (B exclusive, rows grow downward); default: all");
  cmd->add_option("--strip-y", o->strip_y, "Rows A:B of the strip-intensity signal, within --rows; default: --rows");
  cmd->add_option("--plot", o->plot, "Picture PNG (default: OUTPUT with .png)");
  cmd->add_flag("--no-pictures", o->no_pictures, "Write only the HDF5 file (and a --plot named explicitly)");
  add_binarize_options(cmd, o->sym.binarize, o->method);
  cmd->add_option("--bed-window-d", o->bed_window_d,
                  "Width over which a column's bed signals are gathered, particle diameters (with a known diameter)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  add_bed_weight_options(cmd, o->bed_weight, "the bed signals");
  cmd->add_option("--truth-window-d", o->truth_window_d,
                  "Simulation input: x window of the particle truth per column, particle diameters")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_flag("--follow-base", o->follow_base,
                "Movies: work in the container's frame, from the base plate detected in each frame (docs/base.md); "
                "simulation files use their recorded box position");
  auto* ts = cmd->add_flag("--two-sided", o->two_sided,
                           "Particles both darker and lighter than the background (default for two-species simulations)");
  cmd->add_flag("--one-sided", o->one_sided, "Never use the two-sided threshold")->excludes(ts);
  cmd->add_option("--min-periods", o->sym.min_periods, "Fewer drive periods recorded: undetermined")
      ->capture_default_str();
  cmd->add_option("--similar", o->sym.similar, "Similarity S above which frames count as alike (0..1)")
      ->capture_default_str();
  cmd->add_option("--static-motion", o->sym.static_motion,
                  "Coherent rms intensity change (fraction of full scale) below which a column is static")
      ->capture_default_str();
  cmd->add_option("--min-segment-columns", o->sym.min_segment_columns,
                  "Runs shorter than this between two equal runs are absorbed")
      ->capture_default_str();
  cmd->callback([o] { run_symmetry(*o); });
}

}  // namespace shakelab::tools
