// shakelab symmetry MOVIE --fps 1000 --shake-hz 27.3 -o sym.h5 --plot sym.png:
// where along the cell the bed moves with period 1, period 2 (f/2), asynchronously
// or not at all; per-column measures, segments, a summary line and pictures.
// Without --shake-hz a first pass estimates the drive frequency and a second pass
// analyses with it (the input is opened twice through open_input).
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "common.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/interrupt.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/vision/plot.hpp"
#include "shakelab/vision/progress.hpp"
#include "shakelab/vision/symmetry.hpp"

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
};

cv::Scalar class_color(vision::TemporalClass c) {
  using C = vision::TemporalClass;
  switch (c) {
    case C::kPeriod2: return vision::palette(1);       // vermillion
    case C::kPeriod1: return vision::palette(2);       // bluish green
    case C::kAsynchronous: return vision::palette(0);  // blue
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
void stretch_rows(vision::Heatmap& m, int min_rows) {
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
  // Space-time diagram of the surface height over the first ~8 periods at the full
  // frame rate (longer spans would be averaged away by the picture's resolution).
  const std::int64_t shown = std::min<std::int64_t>(
      sig.frames, std::max<std::int64_t>(200, r.frames_per_period > 0 ? std::lround(8 * r.frames_per_period) : 200));
  // Maps have one value per pixel column (each column's value spread over its
  // extent), so that narrow cells still give a readable picture.
  std::vector<int> col_of(static_cast<std::size_t>(image_width), 0);
  for (std::size_t c = 0; c < r.columns.size(); ++c)
    for (int x = r.columns[c].begin_px; x < r.columns[c].end_px; ++x) col_of[static_cast<std::size_t>(x)] = static_cast<int>(c);
  vision::Heatmap st;
  st.rows = static_cast<int>(shown);
  st.cols = image_width;
  st.values.resize(static_cast<std::size_t>(shown) * image_width);
  // Each column's height minus its mean, over its s.d. (over the frames shown): a
  // gas's large excursions would otherwise swamp the colour scale of a bed's wave.
  std::vector<double> mean(static_cast<std::size_t>(cols), 0.0), sd(static_cast<std::size_t>(cols), 0.0);
  for (std::int64_t t = 0; t < shown; ++t)
    for (int c = 0; c < cols; ++c) mean[c] += sig.surface_px[static_cast<std::size_t>(t) * cols + c] / double(shown);
  for (std::int64_t t = 0; t < shown; ++t)
    for (int c = 0; c < cols; ++c) {
      const double d = sig.surface_px[static_cast<std::size_t>(t) * cols + c] - mean[c];
      sd[c] += d * d / double(shown);
    }
  for (auto& v : sd) v = std::sqrt(v) > 1e-6 ? std::sqrt(v) : 1.0;
  for (std::int64_t t = 0; t < shown; ++t)
    for (int x = 0; x < image_width; ++x) {
      const int c = col_of[x];
      st.values[static_cast<std::size_t>(t) * image_width + x] =
          static_cast<float>((sig.surface_px[static_cast<std::size_t>(t) * cols + c] - mean[c]) / sd[c]);
    }
  st.value_limits = std::make_pair(-2.0, 2.0);
  st.colormap = cv::COLORMAP_TWILIGHT_SHIFTED;
  st.x_min = 0;
  st.x_max = image_width / xs;
  st.y_min = 0;
  st.y_max = r.fps > 0 ? shown / r.fps : static_cast<double>(shown);
  st.y_down = true;
  st.title = "Bed-surface height per column, standardised, space-time (first " + std::to_string(shown) + " frames)";
  st.x_label = xl;
  st.y_label = "time (s), downward";
  st.value_label = "(height - mean) / s.d.";
  st.max_height_px = 700;
  stretch_rows(st, 80);
  cv::Mat top = vision::render(st);
  cv::Mat bar = class_bar(r, top.cols, image_width, vision::heatmap_data_box(st));
  std::vector<cv::Mat> parts{top, bar};
  if (!r.frequency_hz.empty()) {
    vision::Heatmap sp;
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
    sp.title = "Power spectrum per column (surface, centre of mass, strip intensity; normalised)";
    sp.x_label = xl;
    sp.y_label = "frequency (Hz)";
    sp.value_label = "log10 power fraction";
    sp.colormap = cv::COLORMAP_INFERNO;
    sp.max_height_px = 600;
    stretch_rows(sp, 80);
    sp.y_markers = {{0.5 * r.shake_hz, "f/2"}, {r.shake_hz, "f"}};
    if (2 * r.shake_hz <= r.frequency_hz.back()) sp.y_markers.push_back({2 * r.shake_hz, "2f"});
    cv::Mat m = vision::render(sp);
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
  vision::write_png(path, all);
}

void write_h5(vision::H5Writer& h5, const vision::SymmetryResult& r, const vision::ColumnSignals& sig,
              const std::vector<std::int64_t>& frame_index, const SymmetryOpts& o, const vision::SymmetryOptions& so,
              double d_px, const std::string& summary, bool complete, std::int64_t frames_lost, int row_bin_px) {
  using vision::Attrs;
  const std::string g = "/symmetry";
  // H5Writer::write checks nameExists(name), which fails when the parent group is
  // missing: make the groups first.
  try {
    for (const char* grp : {"/symmetry", "/symmetry/segments", "/symmetry/signals"}) h5.file().createGroup(grp);
  } catch (const H5::Exception& e) {
    throw Error("cannot create groups in '" + h5.path() + "': " + e.getDetailMsg());
  }
  const std::size_t nc = r.columns.size();
  std::vector<float> x_px(nc), x_d(nc), conf(nc), s1(nc), s2(nc), mot(nc), ph(nc), p1(nc), p2(nc), bb(nc);
  std::vector<std::int32_t> b_px(nc), e_px(nc);
  std::vector<std::int8_t> cls(nc), raw(nc);
  for (std::size_t i = 0; i < nc; ++i) {
    const auto& c = r.columns[i];
    x_px[i] = 0.5f * static_cast<float>(c.begin_px + c.end_px);
    x_d[i] = d_px > 0 ? static_cast<float>(x_px[i] / d_px) : 0.0f;
    b_px[i] = c.begin_px;
    e_px[i] = c.end_px;
    cls[i] = static_cast<std::int8_t>(c.cls);
    raw[i] = static_cast<std::int8_t>(c.raw_cls);
    conf[i] = static_cast<float>(c.confidence);
    s1[i] = static_cast<float>(c.similarity_1);
    s2[i] = static_cast<float>(c.similarity_2);
    mot[i] = static_cast<float>(c.motion_rms);
    ph[i] = static_cast<float>(c.power_half);
    p1[i] = static_cast<float>(c.power_1);
    p2[i] = static_cast<float>(c.power_2);
    bb[i] = static_cast<float>(c.broadband);
  }
  const std::string codes = "0 undetermined, 1 static, 2 period-1, 3 period-2, 4 asynchronous";
  auto px = [](const char* def) { return Attrs{{"units", std::string("px")}, {"definition", std::string(def)}}; };
  auto frac = [](const char* def) {
    return Attrs{{"units", std::string("fraction (dimensionless)")}, {"definition", std::string(def)}};
  };
  h5.write(g + "/x_px", x_px, px("column centre, x right"));
  if (d_px > 0) h5.write(g + "/x_d", x_d, {{"units", std::string("particle diameters")}});
  h5.write(g + "/column_begin_px", b_px, px("first pixel column of the column"));
  h5.write(g + "/column_end_px", e_px, px("one past the last pixel column"));
  h5.write(g + "/class", cls, {{"units", std::string("code")}, {"codes", codes},
                               {"definition", std::string("class after absorbing short runs (see raw_class)")}});
  h5.write(g + "/raw_class", raw, {{"units", std::string("code")}, {"codes", codes},
                                   {"definition", std::string("class from the column's own measures")}});
  h5.write(g + "/confidence", conf, frac("0 = on a decision boundary, 1 = far from every boundary"));
  h5.write(g + "/similarity_1", s1, frac("S(tau) = 1 - <|p(t)-p(t-tau)|^2> / (2 sum var p), tau = 1/f"));
  h5.write(g + "/similarity_2", s2, frac("S(2 tau), as similarity_1 at twice the lag"));
  h5.write(g + "/motion_rms", mot, {{"units", std::string("fraction of full scale")},
                                    {"definition", std::string("sqrt(lag-1-frame autocovariance per block)")}});
  h5.write(g + "/power_half", ph, frac("fraction of signal power in the line at f/2"));
  h5.write(g + "/power_1", p1, frac("fraction of signal power in the line at f"));
  h5.write(g + "/power_2", p2, frac("fraction of signal power in the line at 2f"));
  h5.write(g + "/broadband", bb, frac("fraction of signal power outside all lines k f/2, k = 1..8"));
  // Segments.
  const std::size_t ns = r.segments.size();
  std::vector<std::int8_t> sc(ns);
  std::vector<std::int32_t> sb(ns), se(ns), sf(ns), sl(ns);
  std::vector<float> sbd(ns), sed(ns);
  for (std::size_t i = 0; i < ns; ++i) {
    const auto& s = r.segments[i];
    sc[i] = static_cast<std::int8_t>(s.cls);
    sb[i] = s.begin_px;
    se[i] = s.end_px;
    sf[i] = s.first_column;
    sl[i] = s.last_column;
    sbd[i] = d_px > 0 ? static_cast<float>(s.begin_px / d_px) : 0.0f;
    sed[i] = d_px > 0 ? static_cast<float>(s.end_px / d_px) : 0.0f;
  }
  h5.write(g + "/segments/class", sc, {{"units", std::string("code")}, {"codes", codes}});
  h5.write(g + "/segments/begin_px", sb, px("left edge of the segment"));
  h5.write(g + "/segments/end_px", se, px("right edge (exclusive)"));
  h5.write(g + "/segments/first_column", sf, {{"units", std::string("column index")}});
  h5.write(g + "/segments/last_column", sl, {{"units", std::string("column index (inclusive)")}});
  if (d_px > 0) {
    h5.write(g + "/segments/begin_d", sbd, {{"units", std::string("particle diameters")}});
    h5.write(g + "/segments/end_d", sed, {{"units", std::string("particle diameters")}});
  }
  h5.write_string(g + "/summary", summary);
  std::string warn;
  for (const auto& w : r.warnings) warn += (warn.empty() ? "" : "\n") + w;
  h5.write_string(g + "/warnings", warn);
  // Time signals and spectrum map.
  const hsize_t nf = static_cast<hsize_t>(sig.frames), ncol = static_cast<hsize_t>(sig.columns);
  const Attrs axes{{"axes", std::string("frame, column")}};
  auto with = [&](Attrs a, const char* units, const char* def) {
    a.push_back({"units", std::string(units)});
    a.push_back({"definition", std::string(def)});
    return a;
  };
  if (nf > 0) {
    h5.write(g + "/signals/surface_height_px", sig.surface_px.data(), {nf, ncol},
             with(axes, "px", "bed-surface height above the region bottom (z up)"));
    h5.write(g + "/signals/com_height_px", sig.com_px.data(), {nf, ncol},
             with(axes, "px", "centre-of-mass height of the solid pixels above the region bottom"));
    h5.write(g + "/signals/strip_intensity", sig.intensity.data(), {nf, ncol},
             with(axes, "fraction of full scale (0..1)", "mean intensity of the column in the strip"));
  }
  h5.write(g + "/frame_index", frame_index, {{"units", std::string("frame number in source")}});
  if (!r.frequency_hz.empty()) {
    h5.write(g + "/frequency_hz", r.frequency_hz, {{"units", std::string("Hz")}});
    h5.write(g + "/spectrum", r.spectrum.data(), {ncol, static_cast<hsize_t>(r.frequency_hz.size())},
             {{"units", std::string("fraction of power per bin")},
              {"axes", std::string("column, frequency bin (see frequency_hz)")},
              {"definition", std::string("mean of the normalised Hann-windowed, detrended power spectra of the "
                                         "three signals")}});
  }
  Attrs a{{"fps", r.fps},
          {"shake_hz", r.shake_hz},
          {"shake_hz_source", std::string(r.shake_hz_estimated ? "estimated" : (r.shake_hz > 0 ? "given" : "unknown"))},
          {"frames", std::int64_t{r.frames}},
          {"frames_lost", frames_lost},
          {"periods", r.periods},
          {"frames_per_period", r.frames_per_period},
          {"determined", std::int64_t{r.determined ? 1 : 0}},
          {"complete", std::int64_t{complete ? 1 : 0}},
          {"column_px", std::int64_t{so.column_px}},
          {"row_bin_px", std::int64_t{row_bin_px}},
          {"region_rows", std::vector<double>{double(so.region.row_begin), double(so.region.row_end)}},
          {"strip_rows", std::vector<double>{double(so.strip.row_begin), double(so.strip.row_end)}},
          {"threshold", std::string(vision::to_string(so.binarize.method))},
          {"min_periods", so.min_periods},
          {"min_frames_per_period", so.min_frames_per_period},
          {"static_motion", so.static_motion},
          {"similar", so.similar},
          {"period2_gap", so.period2_gap},
          {"half_line", so.half_line},
          {"drift_fraction", so.drift_fraction},
          {"min_segment_columns", std::int64_t{so.min_segment_columns}},
          {"roi", o.in.roi.empty() ? std::string("full frame") : o.in.roi}};
  if (r.shake_hz_estimated || !r.drive.note.empty()) {
    a.push_back({"drive_estimate_hz", r.drive.shake_hz});
    a.push_back({"drive_line_strength", r.drive.line_strength});
    a.push_back({"drive_estimate_note", r.drive.note});
  }
  if (d_px > 0) a.push_back({"particle_diameter_px", d_px});
  h5.set_attrs(g, a);
}

// One pass over the input. Returns false if interrupted.
bool run_pass(const SymmetryOpts& o, const vision::SymmetryOptions&, const std::string& label,
              vision::FrameSource& src, vision::SymmetryAnalyzer& a, std::vector<std::int64_t>& frame_index) {
  vision::Progress bar(label, src.selected_count(), "frames", o.in.quiet);
  vision::Frame f;
  frame_index.clear();
  try {
    while (src.next(f)) {
      a.add(f.pixels.view(), f.bit_depth);
      frame_index.push_back(f.index);
      bar.update(a.frames());
      vision::throw_if_interrupted();
    }
  } catch (const Interrupted&) {
    bar.finish();
    return false;
  }
  bar.finish();
  return true;
}

void run_symmetry(const SymmetryOpts& o) {
  if (o.output.empty()) throw Error("-o/--output is required (an .h5 file)");
  vision::SymmetryOptions so = o.sym;
  so.binarize.method = vision::parse_threshold_method(o.method);
  if (o.column_d > 0) {
    if (!(o.diameter_px > 0)) throw Error("--column-d needs --particle-diameter-px (the particle diameter in px)");
    so.column_px = std::max(1, static_cast<int>(std::lround(o.column_d * o.diameter_px)));
  }
  if (!o.rows.empty()) {
    const auto [a, b] = vision::parse_int_interval(o.rows, "--rows");
    so.region = {a, b};
  }
  if (!o.strip_y.empty()) {
    const auto [a, b] = vision::parse_int_interval(o.strip_y, "--strip-y");
    so.strip = {a, b};
  }
  auto src = vision::prefetch(open_input(o.in));
  so.fps = src->fps();
  if (!(so.fps > 0))
    throw Error("'" + o.in.path + "' stores no frame rate: give the recording rate with --fps (frames/s)");
  so.validate();
  vision::OutputFile out(o.output);  // checks the directory before the long pass
  std::vector<std::int64_t> frame_index;
  vision::DriveEstimate drive;
  bool estimated = false;
  std::unique_ptr<vision::SymmetryAnalyzer> analyzer;
  bool complete = true;
  bool from_file = false;
  if (!(so.shake_hz > 0) && src->info().drive_hz > 0) {
    // Simulation files record their drive frequency: no need to estimate it.
    so.shake_hz = src->info().drive_hz;
    from_file = true;
    std::fprintf(stderr, "symmetry: drive frequency %.6g Hz, as recorded in '%s'\n", so.shake_hz, o.in.path.c_str());
  }
  if (!(so.shake_hz > 0)) {
    // Pass 1: signals only, then the drive frequency from them. If it is not
    // detectable, this pass is the result (every column undetermined, with the
    // reason as a warning).
    analyzer = std::make_unique<vision::SymmetryAnalyzer>(so, src->width(), src->height());
    if (!run_pass(o, so, "symmetry 1/2 (drive frequency)", *src, *analyzer, frame_index)) throw Interrupted();
    drive = vision::estimate_drive_frequency(analyzer->signals(), so.fps, so);
    if (drive.found) {
      so.shake_hz = drive.shake_hz;
      estimated = true;
      std::fprintf(stderr, "symmetry: drive frequency estimated as %.5g Hz (%s)\n", drive.shake_hz, drive.note.c_str());
      src = vision::prefetch(open_input(o.in));
      analyzer.reset();
    }
  }
  if (!analyzer) {
    analyzer = std::make_unique<vision::SymmetryAnalyzer>(so, src->width(), src->height());
    complete = run_pass(o, so, estimated ? "symmetry 2/2" : "symmetry", *src, *analyzer, frame_index);
  }
  if (analyzer->frames() == 0) throw Error("'" + o.in.path + "': the frame range selects no frames");
  vision::SymmetryResult r = analyzer->finish();
  if (estimated) {
    r.shake_hz_estimated = true;
    r.drive = drive;
  }
  const double d_px = o.diameter_px;
  const std::string summary = vision::summarize(r, d_px);
  {
    vision::H5Writer h5(out.temp_path().string());
    h5.write_provenance(provenance_for(*src));
    write_h5(h5, r, analyzer->signals(), frame_index, o, so, d_px, summary, complete, src->frames_lost(),
             analyzer->row_bin_px());
    h5.close();
  }
  if (!complete) {
    out.keep_partial();
    std::fprintf(stderr, "symmetry: interrupted after %lld frames; kept as %s (attribute complete=0)\n",
                 static_cast<long long>(analyzer->frames()), out.temp_path().c_str());
    throw Interrupted();
  }
  const std::string plot = !o.plot.empty() ? o.plot : (o.no_pictures ? "" : sibling(o.output, ".png"));
  if (!plot.empty()) write_picture(plot, r, analyzer->signals(), src->width(), d_px, summary);
  out.commit();
  for (const auto& w : r.warnings) std::fprintf(stderr, "symmetry: warning: %s\n", w.c_str());
  std::fprintf(stderr, "symmetry: %lld frames, f = %.5g Hz (%s), %.3g periods, %zu columns of %d px -> %s%s%s\n",
               static_cast<long long>(r.frames), r.shake_hz,
               estimated ? "estimated" : (from_file ? "from the file" : (r.shake_hz > 0 ? "given" : "unknown")), r.periods, r.columns.size(),
               so.column_px, o.output.c_str(), plot.empty() ? "" : ", ", plot.c_str());
  std::printf("%s\n", summary.c_str());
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
                  "Drive frequency f in Hz; default: estimated from the cell-averaged signals (base motion)")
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
