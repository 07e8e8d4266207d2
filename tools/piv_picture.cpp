// Pictures of PIV fields (tools/piv_picture.hpp).
#include "piv_picture.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "shakelab/tools/plot.hpp"

namespace shakelab::tools {

namespace {

double zoom_for(int w, int h) { return std::clamp(900.0 / std::max(w, h), 0.25, 4.0); }

// Draw every `thin`-th vector so that arrows are at least 20 screen px apart.
int thin_for(const piv::VectorField& f, double zoom) {
  return std::max(1, static_cast<int>(std::ceil(20.0 / (std::max(1, f.step_px) * zoom))));
}

// Pictures are drawn on the calling thread. OpenCV's parallel_for_ (resize, colour
// conversion, colour maps) would otherwise start TBB at the first picture of a
// process: a worker thread with its stack, libtbbmalloc, and TBB's search for libirml
// and libiomp5, which cost more than the picture itself for a one-pair `piv` (issue
// 14, start-up). The pixels are the same: these functions split rows between
// threads, and no row's result depends on the split. cv::setNumThreads(0) is
// OpenCV's "run everything sequentially" (1 or -1 would initialise a TBB arena). The
// count is process-wide and stays 0 after the first picture: it is not put back,
// because putting back OpenCV's default initialises TBB all the same; in the
// commands that draw these pictures (`piv`, `compare`) the analyses run on their own
// threads, not OpenCV's.
void draw_serially() {
  static const bool done = [] {
    cv::setNumThreads(0);
    return true;
  }();
  (void)done;
}

}  // namespace

namespace {
// The q-quantile (0..1) of the speed of valid and replaced vectors; `fallback` if none.
double speed_quantile(const piv::VectorField& f, double q, double fallback) {
  const auto sp = piv::speed(f);
  std::vector<double> usable;
  for (std::size_t i = 0; i < f.size(); ++i)
    if (f.flag[i] == piv::Flag::kValid || f.flag[i] == piv::Flag::kReplaced) usable.push_back(sp[i]);
  if (usable.empty()) return fallback;
  const auto k = static_cast<std::size_t>(std::min<double>(usable.size() - 1, q * usable.size()));
  std::nth_element(usable.begin(), usable.begin() + static_cast<std::ptrdiff_t>(k), usable.end());
  return usable[k];
}
}  // namespace

double auto_arrow_scale(int width, int height, const piv::VectorField& f) {
  // The 98th-percentile arrow is 0.9 (thinned) grid steps long: a few fast vectors
  // (an impeller among slow flow, test4) no longer set the scale, and arrows longer
  // than twice that are drawn capped (render_field).
  const double p98 = std::max(1e-3, speed_quantile(f, 0.98, 1.0));
  return 0.9 * std::max(1, f.step_px) * thin_for(f, zoom_for(width, height)) / p98;
}

// The vorticity map beside the arrows (colour, any size; scaled by the caller).
cv::Mat vorticity_picture(const piv::VectorField& f) {
  Heatmap m;
  m.title = "vorticity (> 0 clockwise)";
  m.x_label = "x (px)";
  m.y_label = "y (px, down)";
  m.value_label = "1/frame";
  m.rows = f.ny;
  m.cols = f.nx;
  m.values = piv::vorticity(f);
  for (std::size_t i = 0; i < f.size(); ++i)
    if (f.flag[i] == piv::Flag::kMasked || f.flag[i] == piv::Flag::kInvalid) m.values[i] = NAN;
  double vmax = 1e-6;
  for (float q : m.values)
    if (std::isfinite(q)) vmax = std::max(vmax, static_cast<double>(std::abs(q)));
  m.value_limits = std::make_pair(-vmax, vmax);
  // The heat map draws at most 4 px per cell, so a small field (a 256 px image gives
  // ~31 columns) makes an axis too short for its tick labels, which then run
  // together; each cell is repeated k x k times so that the map is >= 400 px wide
  // (nearest-neighbour look unchanged).
  const int k = std::max(1, static_cast<int>(std::ceil(100.0 / std::max(1, std::min(f.nx, f.ny)))));
  if (k > 1) {
    std::vector<float> up(static_cast<std::size_t>(f.nx) * k * f.ny * k);
    for (int r = 0; r < f.ny * k; ++r)
      for (int c = 0; c < f.nx * k; ++c)
        up[static_cast<std::size_t>(r) * f.nx * k + c] = m.values[f.at(c / k, r / k)];
    m.values = std::move(up);
    m.rows = f.ny * k;
    m.cols = f.nx * k;
  }
  m.colormap = cv::COLORMAP_JET;
  m.x_min = f.x_px.front() - 0.5 * f.step_px;
  m.x_max = f.x_px.back() + 0.5 * f.step_px;
  m.y_min = f.y_px.front() - 0.5 * f.step_px;
  m.y_max = f.y_px.back() + 0.5 * f.step_px;
  m.y_down = true;
  cv::Mat vort = render(m);
  if (vort.channels() == 1) cv::cvtColor(vort, vort, cv::COLOR_GRAY2BGR);
  return vort;
}

// Arrows coloured by speed over the frame, beside a vorticity map.
cv::Mat render_field(const piv::FloatImage& frame, const piv::VectorField& f, const std::string& title,
                     double arrow_scale) {
  draw_serially();
  const int w = frame.width(), h = frame.height();
  const double zoom = zoom_for(w, h);
  cv::Mat grey(h, w, CV_8UC1);
  float lo = 1e30f, hi = -1e30f;
  for (std::size_t i = 0; i < frame.size(); ++i) {
    lo = std::min(lo, frame.data()[i]);
    hi = std::max(hi, frame.data()[i]);
  }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      grey.at<std::uint8_t>(y, x) =
          static_cast<std::uint8_t>(hi > lo ? 40 + 140 * (frame(x, y) - lo) / (hi - lo) : 0);  // dimmed
  // Everything is drawn into one picture allocated once (the frame and the vorticity
  // map were separate pictures copied together: a few MB of fresh pages per pair,
  // and page faults are most of a small pair's picture time on this machine). The
  // sizes are those cv::resize computes for a zoom and for the map's height.
  const cv::Mat vort = vorticity_picture(f);
  const cv::Size zs(cv::saturate_cast<int>(w * zoom), cv::saturate_cast<int>(h * zoom));
  const int rows = zs.height + 60;
  const int vort_w = static_cast<int>(vort.cols * double(rows) / vort.rows);
  cv::Mat out(rows, zs.width + vort_w, CV_8UC3);
  cv::Mat panel = out(cv::Rect(0, 0, zs.width, rows));
  panel(cv::Rect(0, 0, zs.width, 60)).setTo(cv::Scalar(255, 255, 255));
  cv::Mat img = out(cv::Rect(0, 60, zs.width, zs.height));
  {
    // Grey to BGR only copies the channel, so zooming the one channel first gives
    // the same pixels with a third of the work.
    cv::Mat zoomed;
    cv::resize(grey, zoomed, cv::Size(), zoom, zoom, cv::INTER_AREA);
    CV_Assert(zoomed.size() == zs);
    cv::cvtColor(zoomed, img, cv::COLOR_GRAY2BGR);
    CV_Assert(img.data == out.ptr(60));  // drawn in place, not reallocated
  }
  const auto sp = piv::speed(f);
  // Colour saturates at the 98th percentile of speed, as the arrow scale does.
  const double smax = speed_quantile(f, 0.98, 0.0);
  const int thin = thin_for(f, zoom);
  const double scale = arrow_scale > 0 ? arrow_scale : auto_arrow_scale(w, h, f);
  // Drawn arrows are capped at twice the 98th-percentile length (screen px).
  const double cap_px = 2.0 * std::max(1e-3, smax) * scale * zoom;
  int capped = 0;
  cv::Mat lut(1, 256, CV_8UC1);
  for (int i = 0; i < 256; ++i) lut.at<std::uint8_t>(0, i) = static_cast<std::uint8_t>(i);
  cv::Mat colours;
  cv::applyColorMap(lut, colours, cv::COLORMAP_VIRIDIS);
  for (int iy = thin / 2; iy < f.ny; iy += thin)
    for (int ix = thin / 2; ix < f.nx; ix += thin) {
      const std::size_t i = f.at(ix, iy);
      const cv::Point2d p0(f.x_px[ix] * zoom, f.y_px[iy] * zoom);
      if (f.flag[i] == piv::Flag::kMasked) continue;
      if (f.flag[i] == piv::Flag::kInvalid) {
        cv::drawMarker(img, p0, cv::Scalar(60, 60, 230), cv::MARKER_TILTED_CROSS, 6, 1);
        continue;
      }
      const int c = smax > 0 ? static_cast<int>(std::lround(255 * sp[i] / smax)) : 0;
      const auto v = colours.at<cv::Vec3b>(0, std::clamp(c, 0, 255));
      cv::Point2d d(f.u[i] * scale * zoom, f.v[i] * scale * zoom);
      const double len = std::hypot(d.x, d.y);
      if (arrow_scale <= 0 && len > cap_px) d *= cap_px / len, ++capped;
      const cv::Point2d p1 = p0 + d;
      cv::arrowedLine(img, p0, p1, cv::Scalar(v[0], v[1], v[2]), f.flag[i] == piv::Flag::kValid ? 2 : 1, cv::LINE_AA,
                      0, 0.3);
    }
  char note[200];
  const std::string which = thin == 1 ? "all vectors" : "every " + std::to_string(thin) + "-th vector";
  std::snprintf(note, sizeof note, "%s, length x%.3g%s; colour: speed 0 .. %.3g px/frame (98th pct); red x: invalid",
                which.c_str(), scale, capped ? " (longest capped)" : "", smax);
  cv::putText(panel, title, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {0, 0, 0}, 1, cv::LINE_AA);
  cv::putText(panel, note, {8, 48}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 0, 0}, 1, cv::LINE_AA);
  cv::Mat right = out(cv::Rect(zs.width, 0, vort_w, rows));
  cv::resize(vort, right, right.size(), 0, 0, cv::INTER_AREA);
  CV_Assert(right.data == out.ptr(0) + 3 * zs.width);
  return out;
}

}  // namespace shakelab::tools
