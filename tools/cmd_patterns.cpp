// shakelab patterns INPUT -o patterns.h5: the study's pattern names per column and
// for the whole run (docs/patterns.md), from the temporal symmetry, the
// container-frame solid-fraction profiles and an optional time-mean velocity field.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <optional>
#include <opencv2/imgproc.hpp>

#include "common.hpp"
#include "guard.hpp"
#include "frame_loop.hpp"
#include "shakelab/piv/field_io.hpp"
#include "shakelab/sim/particle_symmetry.hpp"
#include "shakelab/sim/sim_file.hpp"
#include "shakelab/tools/plot.hpp"
#include "shakelab/vision/base_io.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/vision/patterns_io.hpp"

namespace shakelab::tools {
namespace {

struct PatternsOpts {
  InputOptions in;
  vision::PatternAnalysisOptions a;
  double column_d = 2;
  std::string rows, method = "otsu", output, plot, piv;
  double base_row = std::nan(""), base_amplitude_px = 0, base_phase_rad = 0;
  double flow_min_fraction = 0.1;
  double diameter_px = 0;  // required for movies; simulation files: the camera's
  bool no_pictures = false;
  bool follow_base = false;
  BedWeightOptions bed_weight;  // --bed-weight, --cell-depth-d (SymmetryOptions::bed_line_density)
};

// Where the base is in each frame: a simulation file's box position through the
// renderer's camera, or the base given on the command line (fixed, or moving as
// R - A sin(2 pi f t + phase)); NaN when neither is known.
struct BaseTrack {
  std::vector<double> row;  // per source frame (simulation files)
  std::vector<double> lid;  // the lid's inner face per source frame (simulation files)
  double fixed = std::nan(""), amp = 0, phase = 0, hz = 0, fps = 0, roi_y = 0, rest = std::nan("");
  vision::BaseSeriesBuilder* detect = nullptr;  // --follow-base: the base found in each frame
  double operator()(const vision::Frame& f) const {
    if (detect) {
      detect->add(f, std::nan(""));
      return detect->series().row_px.back();  // rows of the delivered frame; NaN where not found
    }
    if (!row.empty())
      return f.index >= 0 && f.index < static_cast<std::int64_t>(row.size()) ? row[f.index] - roi_y : std::nan("");
    return fixed - amp * std::sin(2 * std::numbers::pi * hz * f.index / fps + phase) - roi_y;
  }
  double lid_row(const vision::Frame& f) const {
    return f.index >= 0 && f.index < static_cast<std::int64_t>(lid.size()) ? lid[f.index] - roi_y : std::nan("");
  }
};

cv::Scalar label_color(vision::PatternLabel l) {
  using L = vision::PatternLabel;
  switch (l) {
    case L::kSolid: return {120, 120, 120};
    case L::kBouncing: return palette(2);
    case L::kWave: return palette(1);
    case L::kLeidenfrost: return palette(3);
    case L::kGas: return palette(0);
    case L::kCluster: return palette(4);
    case L::kConvection: return palette(5);
    default: return {230, 230, 230};
  }
}

// Time-mean image with labelled bands, boundaries, rolls and a legend, above the
// container-frame profile of the middle column of each segment.
// Where the profiles keep line-of-sight densities (deep cells), the panel shows what the
// LS test decides on, the time mean of each frame's -ln(1 - c); else the covered fraction.
void write_picture(const std::string& path, const cv::Mat& mean8, const vision::PatternResult& r,
                   const vision::ColumnProfiles& prof, double rest_row, double d, const std::string& summary) {
  // Narrow frames are enlarged (whole pixels) so that legend and caption fit.
  const int k = std::max(1, (900 + mean8.cols - 1) / mean8.cols);
  cv::Mat img;
  cv::resize(mean8, img, {}, k, k, cv::INTER_NEAREST);
  cv::cvtColor(img, img, cv::COLOR_GRAY2BGR);
  const int band = 26;
  cv::Mat top(band, img.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::Mat tint = img.clone();
  for (const auto& s : r.segments) {
    cv::rectangle(tint, cv::Rect(k * s.begin_px, 0, k * (s.end_px - s.begin_px), img.rows), label_color(s.label),
                  cv::FILLED);
    cv::rectangle(top, cv::Rect(k * s.begin_px, 2, k * (s.end_px - s.begin_px), band - 4), label_color(s.label),
                  cv::FILLED);
    for (double xn : s.node_x_px)
      cv::drawMarker(top, {int(k * xn), band / 2}, {0, 0, 0}, cv::MARKER_TRIANGLE_DOWN, 10, 2);
  }
  cv::addWeighted(img, 0.7, tint, 0.3, 0, img);
  for (std::size_t i = 1; i < r.segments.size(); ++i)
    cv::line(img, {k * r.segments[i].begin_px, 0}, {k * r.segments[i].begin_px, img.rows - 1}, {0, 0, 0}, 2);
  for (const auto& roll : r.rolls.rolls) {
    const cv::Point c(int(k * roll.x_px), int(k * (std::isfinite(rest_row) ? rest_row - roll.z_px : mean8.rows / 2)));
    const int rad = std::max(6, int(0.25 * k * (roll.end_px - roll.begin_px)));
    cv::ellipse(img, c, {rad, rad}, 0, 30, 330, {0, 0, 0}, 2, cv::LINE_AA);
    // Arrowhead at the arc's end, pointing along the rotation (screen: y down).
    const bool ccw = roll.counter_clockwise();
    const double a = (ccw ? 30 : 330) * std::numbers::pi / 180, s = ccw ? 1 : -1;  // tangent of the sense of rotation at angle a
    const cv::Point tip(c.x + int(rad * std::cos(a)), c.y + int(rad * std::sin(a)));
    cv::arrowedLine(img, tip - cv::Point(int(s * 8 * std::sin(a)), int(-s * 8 * std::cos(a))), tip, {0, 0, 0}, 2,
                    cv::LINE_AA, 0, 0.9);
  }
  cv::Mat legend(30, img.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  int x = 6;
  for (int i = 1; i <= 7 && x < img.cols - 40; ++i) {
    const auto l = static_cast<vision::PatternLabel>(i);
    cv::rectangle(legend, cv::Rect(x, 8, 14, 14), label_color(l), cv::FILLED);
    cv::putText(legend, vision::to_string(l), {x + 18, 21}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {30, 30, 30}, 1, cv::LINE_AA);
    x += 26 + 9 * int(std::string(vision::to_string(l)).size());
  }
  // Deep cells: what the LS test decides on. Not drawn as a volume fraction: as one,
  // 2 lambda d / (3 D) by the Boolean model, a single frame's -ln(1 - c) of a small bin
  // reads ~30 % high where c fluctuates (docs/fidelity.md 21.2); its ratios, which the
  // inversion takes, are less affected.
  const bool by_line = !prof.line_density.empty();
  const std::vector<double>& values = by_line ? prof.line_density : prof.fraction;
  LinePlot lp;
  lp.title = by_line ? "Time-mean line-of-sight density -ln(1 - c) above the base, middle of each segment"
                     : "Time-mean solid fraction above the base, middle of each segment";
  lp.x_label = by_line ? "line-of-sight density (grain cross-sections per line of sight)" : "solid fraction";
  lp.y_label = "height above the base (d)";
  lp.width_px = std::max(640, img.cols);
  double densest = 0;  // the densest bin drawn
  for (const auto& s : r.segments) {
    if (s.last_column - s.first_column + 1 < 3) continue;
    const int c = (s.first_column + s.last_column) / 2;
    Series ser;
    for (int b = 0; b < prof.bins; ++b) {
      ser.x.push_back(values[static_cast<std::size_t>(c) * prof.bins + b]);
      densest = std::max(densest, ser.x.back());
      ser.y.push_back((b + 0.5) * prof.bin_px / d);
    }
    ser.label = std::string(vision::to_string(s.label)) + " at x = " + std::to_string(int(0.5 * (s.begin_px + s.end_px) / d)) + " d";
    ser.color = label_color(s.label);
    lp.series.push_back(ser);
  }
  // Coverage on its full range; the line density from 0 with room beside the densest layer.
  lp.x_limits = std::make_pair(0.0, by_line && densest > 0 ? 1.1 * densest : 1.0);
  std::string text = summary;
  for (std::size_t p; (p = text.find("\xE2\x80\x93")) != std::string::npos;) text.replace(p, 3, "-");
  // Wrapped at ", " to the picture's width (Hershey simplex 0.45: ~8.5 px a character).
  std::vector<std::string> lines{""};
  for (std::size_t p = 0; p < text.size();) {
    std::size_t q = text.find(", ", p);
    const std::string word = text.substr(p, q == std::string::npos ? std::string::npos : q + 2 - p);
    if (!lines.back().empty() && 8.5 * (lines.back().size() + word.size()) > img.cols - 12) lines.push_back("");
    lines.back() += word;
    p = q == std::string::npos ? text.size() : q + 2;
  }
  cv::Mat caption(8 + 20 * int(lines.size()), img.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  for (std::size_t i = 0; i < lines.size(); ++i)
    cv::putText(caption, lines[i], {6, 19 + 20 * int(i)}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {30, 30, 30}, 1, cv::LINE_AA);
  std::vector<cv::Mat> parts{top, img, legend, caption};
  if (!lp.series.empty()) parts.push_back(render(lp));
  const int w = std::max_element(parts.begin(), parts.end(), [](auto& a, auto& b) { return a.cols < b.cols; })->cols;
  for (auto& p : parts)
    if (p.cols < w) cv::copyMakeBorder(p, p, 0, 0, 0, w - p.cols, cv::BORDER_CONSTANT, cv::Scalar(255, 255, 255));
  cv::Mat all;
  cv::vconcat(parts, all);
  write_png(path, all);
}

// The time-mean PIV field (px/frame, y down; a movie's mean over pairs, or the one
// field of a single-pair file) -> px/s, z up above rest_row (or above the frame's
// bottom when the base is unknown); valid where valid or replaced vectors averaged.
vision::MeanFlow flow_from_piv(const std::string& path, double fps, double rest_row, int height) {
  piv::VectorField v;
  try {
    v = piv::read_mean_field(path);
  } catch (const Error&) {
    v = piv::read_field(path);  // a single-field file has no mean
  }
  const double z0 = std::isfinite(rest_row) ? rest_row : height;
  vision::MeanFlow f;
  for (int ix = 0; ix < v.nx; ++ix) f.x_px.push_back(v.x_px[ix]);
  for (int iz = 0; iz < v.ny; ++iz) {
    const int iy = v.ny - 1 - iz;  // z ascending = rows descending
    f.z_px.push_back(z0 - v.y_px[iy]);
    for (int ix = 0; ix < v.nx; ++ix) {
      const std::size_t k = v.at(ix, iy);
      f.vx.push_back(static_cast<float>(v.u[k] * fps));
      f.vz.push_back(static_cast<float>(-v.v[k] * fps));
      f.valid.push_back(v.flag[k] == piv::Flag::kValid || v.flag[k] == piv::Flag::kReplaced);
    }
  }
  return f;
}

// /sim/fields (box frame, m/s, row 0 at the base) -> mass flux in px/s through the camera.
vision::MeanFlow flow_from_sim(const sim::SimFile& file, const sim::Camera& cam, double roi_x, double min_fraction) {
  vision::MeanFlow f;
  const sim::SimFile::Fields fields = file.read_fields();
  if (fields.nx == 0) return f;
  const auto& vx = fields.vx_m_s;
  const auto& vz = fields.vz_m_s;
  // Cells the grains rarely visit hold the mean of a few passing gas grains, not a
  // flow: only cells with a time-mean solid fraction of at least min_fraction count.
  const auto& phi = fields.solid_fraction;
  const double cell = fields.cell_m;
  const int nz = fields.nz, nx = fields.nx;
  for (int ix = 0; ix < nx; ++ix) f.x_px.push_back(cam.column((ix + 0.5) * cell) - roi_x);
  for (int iz = 0; iz < nz; ++iz) f.z_px.push_back((iz + 0.5) * cell * cam.px_per_m);
  for (std::size_t k = 0; k < vx.size(); ++k) {
    const bool ok = std::isfinite(vx[k]) && std::isfinite(vz[k]) && phi[k] >= min_fraction;
    // The mass flux phi v, not v: averaged over whole periods it is divergence-free
    // in a steady state (continuity), while the occupancy-weighted mean velocity of
    // a bed that flies and lands is not.
    f.vx.push_back(ok ? static_cast<float>(phi[k] * vx[k] * cam.px_per_m) : 0.f);
    f.vz.push_back(ok ? static_cast<float>(phi[k] * vz[k] * cam.px_per_m) : 0.f);
    f.valid.push_back(ok);
  }
  return f;
}

void run_patterns(PatternsOpts o) {
  const bool simulation = sim::is_simulation_file(o.in.path);
  if (!simulation && !(o.diameter_px > 0))
    throw Error("--particle-diameter-px is required for a movie (the columns and the thresholds are in diameters)");
  if (o.diameter_px > 0) o.a.patterns.diameter_px = o.diameter_px;
  o.a.patterns.validate();
  auto& so = o.a.symmetry;
  so.binarize.method = vision::parse_threshold_method(o.method);
  std::optional<sim::SimHeader> header;
  if (simulation) header = sim::SimFile(o.in.path).header();
  const BedWeightChoice bed_weight = choose_bed_weight(o.bed_weight, header ? &*header : nullptr, o.in.path);
  so.bed_line_density = bed_weight.line_density;
  so.column_px = std::max(1, static_cast<int>(std::lround(o.column_d * o.a.patterns.diameter_px)));
  if (!o.rows.empty()) {
    const auto [a, b] = vision::parse_int_interval(o.rows, "--rows");
    so.region = {a, b};
  }
  auto src = open_input(o.in);
  so.fps = src->fps();
  if (!(so.fps > 0)) throw Error("'" + o.in.path + "' stores no frame rate: give --fps (frames/s)");
  if (!(so.shake_hz > 0)) so.shake_hz = src->info().drive_hz;
  so.validate();
  const auto roi = o.in.to_source_options().roi;
  BaseTrack base{{}, {}, o.base_row, o.base_amplitude_px, o.base_phase_rad, so.shake_hz, so.fps, roi ? double(roi->y) : 0.0, o.base_row};
  vision::MeanFlow flow;
  if (simulation) {
    sim::SimFile file(o.in.path);
    const sim::Camera cam = sim::make_camera(file.header(), o.in.render);
    for (double z : file.box_z_m()) {
      base.row.push_back(cam.row(z));
      base.lid.push_back(cam.row(z + file.header().box_height_m));
    }
    base.rest = cam.base_row_px - base.roi_y;
    o.a.patterns.diameter_px = cam.diameter_px;
    // The profile stops half a diameter below the lid (which moves with the base),
    // and both species count as solid (steel dark, glass light). Steel alone needs the
    // two-sided threshold too: the one-sided one takes the lighter side as solid, which
    // for dark steel on the grey background is the empty box.
    o.a.profile.max_height_d = file.header().box_height_m / file.header().particle_diameter_m - 0.5;
    o.a.profile.two_sided = file.header().n_steel > 0;
    so.column_px = std::max(1, static_cast<int>(std::lround(o.column_d * cam.diameter_px)));
    if (o.piv.empty()) flow = flow_from_sim(file, cam, roi ? roi->x : 0, o.flow_min_fraction);
  } else if (std::isfinite(base.rest)) {
    base.rest -= base.roi_y;
  }
  if (o.follow_base && (simulation || std::isfinite(o.base_row)))
    throw Error("--follow-base detects the base in each frame of a movie: not with --base-row or a simulation file "
                "(whose base position is recorded)");
  vision::BaseSeriesBuilder detected({});
  if (o.follow_base) base.detect = &detected;
  if (!o.piv.empty() && !o.follow_base) flow = flow_from_piv(o.piv, so.fps, base.rest, src->height());
  vision::OutputFile out(o.output);
  vision::PatternAnalyzer an(o.a, src->width(), src->height());
  cv::Mat sum(src->height(), src->width(), CV_32F, cv::Scalar(0));  // float: enough for a picture
  double max_level = 1;
  const LoopResult loop = for_each_frame(*src, {"patterns", src->selected_count(), "frames", o.in.quiet},
                                         [&](const vision::Frame& f) {
                                           an.add(f.pixels.view(), f.bit_depth, base(f), base.lid_row(f));
                                           cv::Mat m(f.height(), f.width(), CV_16U, const_cast<std::uint16_t*>(f.pixels.row(0)));
                                           cv::accumulate(m, sum);
                                           max_level = f.max_level();
                                           return true;
                                         });
  require_frames(an.frames(), o.in.path);
  if (o.follow_base) {  // the rest row: the median detected base row
    std::vector<double> rows;
    for (double v : detected.series().row_px)
      if (std::isfinite(v)) rows.push_back(v);
    if (!rows.empty()) {
      std::nth_element(rows.begin(), rows.begin() + rows.size() / 2, rows.end());
      base.rest = rows[rows.size() / 2];
    }
    if (!o.piv.empty()) flow = flow_from_piv(o.piv, so.fps, base.rest, src->height());
  }
  const vision::PatternResult r = an.finish(flow);
  const vision::ColumnProfiles prof = an.profiles();
  const std::string summary = vision::summarize(r, o.a.patterns.diameter_px);
  {
    vision::H5Writer h5(out.temp_path().string());
    h5.write_provenance(provenance_for(*src));
    vision::write_patterns(h5, r, prof, o.a.patterns, summary);
    write_bed_weight_attrs(h5, "/patterns", bed_weight);
    h5.close();
  }
  const std::string plot = !o.plot.empty() ? o.plot : (o.no_pictures ? "" : side_output_path("patterns", "--plot", o.output));
  if (!plot.empty()) {
    cv::Mat mean8;
    sum.convertTo(mean8, CV_8U, 255.0 / (max_level * an.frames()));
    write_picture(plot, mean8, r, prof, base.rest, o.a.patterns.diameter_px, summary);
  }
  commit_or_keep(out, {an.frames(), loop.complete}, "patterns", "frames");
  for (const auto& w : r.reasons) std::fprintf(stderr, "patterns: %s\n", w.c_str());
  std::printf("%s\n", summary.c_str());
}

}  // namespace

void add_patterns_command(CLI::App& app) {
  auto o = std::make_shared<PatternsOpts>();
  auto* cmd = app.add_subcommand("patterns",
                                 "Pattern labels along the cell (solid, BB, UW, LS, gas, cluster, convection) and "
                                 "the whole run's name; HDF5 /patterns/... and a picture");
  add_input_options(cmd, o->in);
  auto& p = o->a.patterns;
  cmd->add_option("-o,--output", o->output, "Output HDF5 file (/patterns/...)")->required();
  cmd->add_option("--shake-hz", o->a.symmetry.shake_hz, "Drive frequency f, Hz (simulation files: recorded)");
  cmd->add_option("--particle-diameter-px", o->diameter_px,
                  "Particle diameter, px (required for movies; simulation files: the camera's)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--column-d", o->column_d, "Column width in particle diameters")->capture_default_str();
  cmd->add_option("--rows", o->rows, "Rows A:B analysed (B exclusive); default all");
  cmd->add_flag("--follow-base", o->follow_base,
                "Movies: find the base plate in each frame (docs/base.md) instead of --base-row");
  cmd->add_option("--base-row", o->base_row, "Row of the base surface at phase 0 (movies; simulation files: known)");
  cmd->add_option("--base-amplitude-px", o->base_amplitude_px, "Base moves as ROW - A sin(2 pi f t + phase), A in px");
  cmd->add_option("--base-phase-rad", o->base_phase_rad, "Phase of the base motion at frame 0, rad");
  cmd->add_option("--piv", o->piv, "Time-mean velocity field: a shakelab piv file (/piv/mean_u, mean_v)");
  cmd->add_option("--flow-min-fraction", o->flow_min_fraction,
                  "Simulation fields: cells with a lower time-mean solid fraction are left out of the flow")
      ->capture_default_str();
  cmd->add_option("--plot", o->plot, "Picture PNG (default: OUTPUT with .png)");
  cmd->add_flag("--no-pictures", o->no_pictures, "Write only the HDF5 file");
  add_binarize_options(cmd, o->a.symmetry.binarize, o->method);
  add_bed_weight_options(cmd, o->bed_weight,
                         "the temporal classes' bed signals and the Leidenfrost measures (inversion, floating layer)");
  cmd->add_option("--dense-fraction", p.dense_fraction, "Peak mean solid fraction for a dense column")->capture_default_str();
  cmd->add_option("--inversion-depth", p.inversion_depth, "LS: 1 - min below peak / peak of the time-mean profile (of -ln(1 - c) with the line bed weight)")->capture_default_str();
  cmd->add_option("--floating-fraction", p.floating_fraction, "LS: share of frames floating")->capture_default_str();
  cmd->add_option("--solid-motion-d", p.solid_motion_d, "Centre-of-mass s.d. (d) below which dense period-1 is solid")
      ->capture_default_str();
  cmd->add_option("--min-flow", p.min_flow_d_per_period, "Rolls: rms mean speed at least this, d per period")
      ->capture_default_str();
  cmd->add_option("--max-divergence-ratio", p.max_divergence_ratio, "Rolls: rms div / rms vorticity above this: noise")
      ->capture_default_str();
  cmd->add_option("--roll-fraction", p.roll_fraction, "Rolls: extremum at least this fraction of the largest; a floating layer is convection where the "
                  "mean flow is at least this fraction of its fastest column's speed, else LS")
      ->capture_default_str();
  cmd->add_option("--layer-fraction", o->a.profile.layer_fraction, "Per frame: solid fraction over 1 d of height that makes a dense layer (with the line bed weight its bottom is "
                  "the lowest 1 d window at half the frame's densest line density)")
      ->capture_default_str();
  cmd->add_flag("--two-sided", o->a.profile.two_sided,
                "Profiles: solid = darker or lighter than the background (two species; automatic for simulation files)");
  cmd->add_option("--max-height-d", o->a.profile.max_height_d, "Profiles up to this height above the base, d (0 = all rows)");
  cmd->add_option("--min-gap-d", o->a.profile.min_gap_d, "Dense layer this far above the base (d): floating")->capture_default_str();
  cmd->add_option("--min-periods", p.min_periods, "Fewer drive periods: undetermined")->capture_default_str();
  cmd->callback([o] { run_patterns(*o); });
}

}  // namespace shakelab::tools
