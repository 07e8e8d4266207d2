// shakelab phase-diagram DIR -o diagram.png: the merged sweep (libsim sweep.hpp) as
// the study's (Gamma, F) diagram: one marker per station with the pattern names,
// boundaries where the label changes, up/down sweeps side by side (hysteresis),
// the segregation and energy-ratio maps beside it; diagram.h5 and diagram.csv.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "common.hpp"
#include "guard.hpp"
#include "shakelab/sim/sweep.hpp"
#include "shakelab/tools/plot.hpp"
#include "shakelab/vision/error.hpp"
#include "shakelab/vision/patterns.hpp"

namespace shakelab::tools {
namespace {

struct DiagramOpts {
  std::string dir, output, h5, csv, overlay, y_axis;
  bool allow_missing = false;
};

// The study's names, one marker shape and colour each (legend order = codes).
cv::Scalar label_color(int code) {
  static const cv::Scalar c[] = {{200, 200, 200}, {120, 120, 120}, palette(2), palette(1),
                                 palette(3),      palette(0),      palette(4), palette(5)};
  return code >= 0 && code < 8 ? c[code] : c[0];
}
void draw_marker(cv::Mat& img, cv::Point p, int code, int s, bool hollow) {
  const cv::Scalar col = label_color(code);
  const int th = hollow ? 2 : cv::FILLED;
  switch (code) {
    case 1: cv::rectangle(img, p - cv::Point(s, s), p + cv::Point(s, s), col, th); break;  // solid: square
    case 2: cv::circle(img, p, s, col, th, cv::LINE_AA); break;                            // BB: circle
    case 3: case 7: {                                                                      // UW / convection: triangles
      const int d = code == 3 ? -1 : 1;
      std::vector<cv::Point> t{p + cv::Point(0, d * s), p + cv::Point(-s, -d * s), p + cv::Point(s, -d * s)};
      hollow ? cv::polylines(img, t, true, col, 2, cv::LINE_AA) : cv::fillConvexPoly(img, t, col, cv::LINE_AA);
      break;
    }
    case 4: {  // LS: diamond
      std::vector<cv::Point> t{p + cv::Point(0, -s), p + cv::Point(s, 0), p + cv::Point(0, s), p + cv::Point(-s, 0)};
      hollow ? cv::polylines(img, t, true, col, 2, cv::LINE_AA) : cv::fillConvexPoly(img, t, col, cv::LINE_AA);
      break;
    }
    case 5: cv::drawMarker(img, p, col, cv::MARKER_TILTED_CROSS, 2 * s, 3); break;  // gas: x
    case 6: cv::drawMarker(img, p, col, cv::MARKER_STAR, 2 * s, 2); break;          // cluster: star
    default: cv::circle(img, p, 3, col, cv::FILLED); break;                          // undetermined: dot
  }
}

// One panel's axes: data (x, y) to pixels, ticks and labels.
struct Axes {
  cv::Mat img;
  cv::Rect box;
  double x0, x1, y0, y1;
  cv::Point at(double x, double y) const {
    return {box.x + int(std::lround((x - x0) / (x1 - x0) * box.width)),
            box.y + box.height - int(std::lround((y - y0) / (y1 - y0) * box.height))};
  }
};
Axes make_axes(const std::string& title, const std::string& y_label, double x0, double x1, double y0, double y1) {
  Axes a{cv::Mat(560, 620, CV_8UC3, cv::Scalar(255, 255, 255)), cv::Rect(70, 40, 520, 440), x0, x1, y0, y1};
  cv::rectangle(a.img, a.box, {0, 0, 0}, 1);
  for (double t : nice_ticks(x0, x1)) {
    if (t < x0 || t > x1) continue;
    const cv::Point p = a.at(t, y0);
    cv::line(a.img, p, p - cv::Point(0, 5), {0, 0, 0}, 1);
    cv::putText(a.img, cv::format("%g", t), p + cv::Point(-8, 18), cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  }
  for (double t : nice_ticks(y0, y1)) {
    if (t < y0 || t > y1) continue;
    const cv::Point p = a.at(x0, t);
    cv::line(a.img, p, p + cv::Point(5, 0), {0, 0, 0}, 1);
    cv::putText(a.img, cv::format("%g", t), p + cv::Point(-40, 5), cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  }
  cv::putText(a.img, title, {10, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {0, 0, 0}, 1, cv::LINE_AA);
  cv::putText(a.img, "Gamma", {a.box.x + a.box.width / 2 - 25, 515}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 0, 0}, 1, cv::LINE_AA);
  cv::putText(a.img, y_label, {8, 545}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  return a;
}

struct Layout {
  std::vector<double> ys, xs;  // distinct y values (rows), distinct Gamma stations
  double dy = 1, dx = 1;       // half cell sizes (mean spacing)
  double x0, x1, y0, y1;
  bool both = false;           // up- and down-sweeps: drawn side by side
  // A station's cell along Gamma: to the midpoints with its neighbours.
  std::pair<double, double> cell(double g) const {
    const auto it = std::lower_bound(xs.begin(), xs.end(), g);
    const double lo = it == xs.begin() ? g - dx : 0.5 * (g + *(it - 1));
    const double hi = it + 1 == xs.end() ? g + dx : 0.5 * (g + *(it + 1));
    return {lo, hi};
  }
};
Layout layout_of(const sim::DiagramData& d, int yi) {
  Layout l;
  std::vector<double>& xs = l.xs;
  bool up = false, down = false;
  for (const auto& p : d.points) {
    up |= p.direction > 0;
    down |= p.direction < 0;
    l.ys.push_back(yi >= 0 ? p.point[static_cast<std::size_t>(yi)] : 0.0);
    xs.push_back(p.station.gamma);
  }
  for (auto* v : {&l.ys, &xs}) {
    std::sort(v->begin(), v->end());
    v->erase(std::unique(v->begin(), v->end()), v->end());
  }
  l.dy = l.ys.size() > 1 ? 0.5 * (l.ys.back() - l.ys.front()) / double(l.ys.size() - 1) : 0.5;
  l.dx = xs.size() > 1 ? 0.5 * (xs.back() - xs.front()) / double(xs.size() - 1) : 0.5;
  l.both = up && down;
  l.x0 = std::max(0.0, xs.front() - l.dx);
  l.x1 = xs.back() + l.dx;
  l.y0 = l.ys.front() - l.dy;
  l.y1 = l.ys.back() + l.dy;
  return l;
}

// The most frequent label over repeats of one (y, Gamma, direction) station.
std::map<std::tuple<double, double, int>, int> majority(const sim::DiagramData& d, int yi) {
  std::map<std::tuple<double, double, int>, std::array<int, 8>> votes;
  for (const auto& p : d.points)
    votes[{yi >= 0 ? p.point[static_cast<std::size_t>(yi)] : 0.0, p.station.gamma, p.direction}]
         [static_cast<std::size_t>(std::clamp(p.station.label, 0, 7))]++;
  std::map<std::tuple<double, double, int>, int> out;
  for (const auto& [k, v] : votes) out[k] = static_cast<int>(std::max_element(v.begin(), v.end()) - v.begin());
  return out;
}

cv::Mat pattern_panel(const sim::DiagramData& d, int yi, const std::string& y_label, const std::string& overlay) {
  const Layout l = layout_of(d, yi);
  Axes a = make_axes(l.both ? "Patterns (filled, black lines: up; hollow, red: down)" : "Patterns and boundaries", y_label, l.x0, l.x1, l.y0, l.y1);
  const auto lab = majority(d, yi);
  // Boundaries: between neighbouring stations of one row and direction whose labels differ.
  std::map<std::pair<double, int>, std::vector<std::pair<double, int>>> rows;
  for (const auto& [k, code] : lab) rows[{std::get<0>(k), std::get<2>(k)}].push_back({std::get<1>(k), code});
  for (auto& [row, st] : rows) {
    std::sort(st.begin(), st.end());
    for (std::size_t i = 1; i < st.size(); ++i)
      if (st[i].second != st[i - 1].second) {
        const double g = 0.5 * (st[i].first + st[i - 1].first);
        const double off = row.second < 0 ? 0.15 * l.dy : 0.0;
        cv::line(a.img, a.at(g, row.first - l.dy + off), a.at(g, row.first + l.dy - off),
                 row.second < 0 ? cv::Scalar(0, 0, 200) : cv::Scalar(0, 0, 0), 2, cv::LINE_AA);
      }
  }
  // ... and between neighbouring rows at one station.
  std::map<std::pair<double, int>, std::vector<std::pair<double, int>>> cols;
  for (const auto& [k, code] : lab) cols[{std::get<1>(k), std::get<2>(k)}].push_back({std::get<0>(k), code});
  for (auto& [col, st] : cols) {
    std::sort(st.begin(), st.end());
    const auto [g0, g1] = l.cell(col.first);
    for (std::size_t i = 1; i < st.size(); ++i)
      if (st[i].second != st[i - 1].second) {
        const double y = 0.5 * (st[i].first + st[i - 1].first);
        cv::line(a.img, a.at(g0, y), a.at(g1, y), col.second < 0 ? cv::Scalar(0, 0, 200) : cv::Scalar(0, 0, 0), 2,
                 cv::LINE_AA);
      }
  }
  for (const auto& [k, code] : lab) {
    const int dir = std::get<2>(k);
    const cv::Point p = a.at(std::get<1>(k), std::get<0>(k)) + cv::Point(l.both ? (dir < 0 ? 7 : -7) : 0, 0);
    draw_marker(a.img, p, code, 7, dir < 0);
  }
  if (!overlay.empty()) {  // name,gamma,y rows: one polyline per name
    std::ifstream f(overlay);
    if (!f) throw Error("--overlay '" + overlay + "': cannot be read");
    std::map<std::string, std::vector<cv::Point>> lines;
    std::string line;
    for (int n = 1; std::getline(f, line); ++n) {
      if (line.empty() || line[0] == '#' || line.rfind("name,", 0) == 0) continue;
      std::stringstream s(line);
      std::string name, g, y;
      std::getline(s, name, ',');
      std::getline(s, g, ',');
      std::getline(s, y, ',');
      char* e1 = nullptr;
      char* e2 = nullptr;
      const double gv = std::strtod(g.c_str(), &e1), yv = std::strtod(y.c_str(), &e2);
      if (name.empty() || e1 == g.c_str() || e2 == y.c_str())
        throw Error("--overlay '" + overlay + "' line " + std::to_string(n) + ": expected NAME,GAMMA,F");
      lines[name].push_back(a.at(gv, yv));
    }
    for (const auto& [name, pts] : lines) {
      cv::polylines(a.img, pts, false, {150, 150, 150}, 2, cv::LINE_AA);
      cv::putText(a.img, name, pts.back() + cv::Point(4, -4), cv::FONT_HERSHEY_SIMPLEX, 0.4, {110, 110, 110}, 1, cv::LINE_AA);
    }
  }
  cv::Mat legend(40, a.img.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  for (int c = 1, x = 14; c <= 7; ++c) {
    draw_marker(legend, {x, 20}, c, 6, false);
    const char* name = vision::to_string(static_cast<vision::PatternLabel>(c));
    cv::putText(legend, name, {x + 10, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.42, {0, 0, 0}, 1, cv::LINE_AA);
    x += 26 + 9 * int(std::string(name).size());
  }
  cv::Mat out;
  cv::vconcat(a.img, legend, out);
  return out;
}

// A map of one per-station value as coloured cells reaching halfway to the
// neighbouring stations (mean over repeats; with both directions, up-sweeps in the
// left half and down-sweeps in the right half of each cell).
cv::Mat value_panel(const sim::DiagramData& d, int yi, const std::string& y_label, const std::string& title,
                    double sim::StationResult::*field) {
  const Layout l = layout_of(d, yi);
  Axes a = make_axes(title, y_label, l.x0, l.x1, l.y0, l.y1);
  std::map<std::tuple<double, double, int>, std::pair<double, int>> mean;
  for (const auto& p : d.points) {
    auto& m = mean[{yi >= 0 ? p.point[static_cast<std::size_t>(yi)] : 0.0, p.station.gamma, p.direction}];
    if (std::isfinite(p.station.*field)) m = {m.first + p.station.*field, m.second + 1};
  }
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& [k, m] : mean)
    if (m.second) lo = std::min(lo, m.first / m.second), hi = std::max(hi, m.first / m.second);
  if (!(hi > lo)) hi = lo + 1;
  for (const auto& [k, m] : mean) {
    if (!m.second) continue;
    const auto [y, g, dir] = k;
    cv::Mat one(1, 1, CV_8U, cv::Scalar(int(255 * (m.first / m.second - lo) / (hi - lo))));
    cv::Mat col;
    cv::applyColorMap(one, col, cv::COLORMAP_VIRIDIS);
    const cv::Vec3b c = col.at<cv::Vec3b>(0, 0);
    auto [gx0, gx1] = l.cell(g);
    if (l.both) (dir < 0 ? gx0 : gx1) = g;  // up-sweep left half, down-sweep right half
    cv::rectangle(a.img, a.at(gx0, y - 0.9 * l.dy), a.at(gx1, y + 0.9 * l.dy), cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
  }
  cv::Mat bar(40, a.img.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  for (int x = 0; x < 300; ++x) {
    cv::Mat one(1, 1, CV_8U, cv::Scalar(x * 255 / 299)), col;
    cv::applyColorMap(one, col, cv::COLORMAP_VIRIDIS);
    const cv::Vec3b c = col.at<cv::Vec3b>(0, 0);
    cv::line(bar, {160 + x, 8}, {160 + x, 22}, cv::Scalar(c[0], c[1], c[2]), 1);
  }
  cv::putText(bar, cv::format("%.3g", lo), {100, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  cv::putText(bar, cv::format("%.3g", hi), {466, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  cv::Mat out;
  cv::vconcat(a.img, bar, out);
  return out;
}

void run_phase_diagram(const DiagramOpts& o) {
  const sim::DiagramData d = sim::merge_sweep(o.dir);
  if (d.points.empty()) throw Error("sweep directory '" + o.dir + "' has no finished task yet");
  if (!d.missing_tasks.empty() && !o.allow_missing)
    throw Error("sweep directory '" + o.dir + "': " + std::to_string(d.missing_tasks.size()) +
                " tasks are not finished (rerun `shakelab sweep`, or --allow-missing to draw what there is)");
  int yi = d.axis_keys.empty() ? -1 : 0;
  if (!o.y_axis.empty()) {
    const auto it = std::find(d.axis_keys.begin(), d.axis_keys.end(), o.y_axis);
    if (it == d.axis_keys.end()) throw Error("--y-axis '" + o.y_axis + "': not an axis of the sweep");
    yi = static_cast<int>(it - d.axis_keys.begin());
  }
  const std::string y_label = yi >= 0 ? d.axis_keys[static_cast<std::size_t>(yi)] : "(no axis)";
  std::vector<cv::Mat> panels{pattern_panel(d, yi, y_label, o.overlay),
                              value_panel(d, yi, y_label, "Segregation delta_z", &sim::StationResult::delta_z),
                              value_panel(d, yi, y_label, "Energy ratio E_s/E_g", &sim::StationResult::energy_ratio)};
  const int h = std::max_element(panels.begin(), panels.end(), [](auto& a, auto& b) { return a.rows < b.rows; })->rows;
  for (auto& p : panels)
    if (p.rows < h) cv::copyMakeBorder(p, p, 0, h - p.rows, 0, 0, cv::BORDER_CONSTANT, cv::Scalar(255, 255, 255));
  cv::Mat all;
  cv::hconcat(panels, all);
  // Drawn first: bad input (an overlay) leaves no output at all.
  sim::write_diagram_h5(d, o.h5.empty() ? side_output_path("phase-diagram", "--h5", o.output) : o.h5, command_line());
  sim::write_diagram_csv(d, o.csv.empty() ? side_output_path("phase-diagram", "--csv", o.output) : o.csv);
  write_png(o.output, all);
  std::printf("phase-diagram: %zu stations of '%s' -> %s (+ .h5, .csv)\n", d.points.size(), d.name.c_str(),
              o.output.c_str());
}

}  // namespace

void add_phase_diagram_command(CLI::App& app) {
  auto o = std::make_shared<DiagramOpts>();
  auto* cmd = app.add_subcommand("phase-diagram",
                                 "Merge a sweep directory into the (Gamma, F) pattern diagram with segregation and "
                                 "energy-ratio maps (PNG, HDF5 /diagram, CSV)");
  cmd->add_option("dir", o->dir, "Sweep directory (shakelab sweep -o DIR)")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("-o,--output", o->output, "Picture (PNG); diagram.h5 and .csv beside it")->required();
  cmd->add_option("--h5", o->h5, "HDF5 output (default: OUTPUT with .h5)");
  cmd->add_option("--csv", o->csv, "CSV output (default: OUTPUT with .csv)");
  cmd->add_option("--overlay", o->overlay, "Boundaries to draw: CSV rows NAME,GAMMA,F (e.g. the study's experiment)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--y-axis", o->y_axis, "Sweep axis on the vertical (default: the first)");
  cmd->add_flag("--allow-missing", o->allow_missing, "Draw the finished tasks even if others are not finished");
  cmd->callback([o] { run_phase_diagram(*o); });
}

}  // namespace shakelab::tools
