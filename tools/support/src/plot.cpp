#include "shakelab/tools/plot.hpp"

#include "shakelab/core/fs_error.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "shakelab/vision/error.hpp"
#include "shakelab/vision/media.hpp"
#include "shakelab/vision/output_file.hpp"

namespace shakelab::tools {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
const cv::Scalar kInk(30, 30, 30), kGrid(225, 225, 225), kWhite(255, 255, 255);

std::string tick_text(double v, double step) {
  char buf[32];
  if (v == 0) return "0";
  const double a = std::fabs(v);
  if (a >= 1e5 || a < 1e-3) {
    std::snprintf(buf, sizeof buf, "%.2g", v);
  } else {
    const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  }
  return buf;
}

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale, int align_x,
          int align_y, const cv::Scalar& color = kInk, int thickness = 1) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, scale, thickness, &base);
  // align: -1 left/top, 0 centre, +1 right/bottom
  at.x -= align_x == 0 ? sz.width / 2 : (align_x > 0 ? sz.width : 0);
  at.y += align_y == 0 ? sz.height / 2 : (align_y < 0 ? sz.height : 0);
  cv::putText(img, s, at, kFont, scale, color, thickness, cv::LINE_AA);
}

void vertical_text(cv::Mat& img, const std::string& s, cv::Point center, double scale) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, scale, 1, &base);
  cv::Mat t(sz.height + base + 4, sz.width + 4, CV_8UC3, kWhite);
  cv::putText(t, s, cv::Point(2, sz.height + 2), kFont, scale, kInk, 1, cv::LINE_AA);
  cv::Mat r;
  cv::rotate(t, r, cv::ROTATE_90_COUNTERCLOCKWISE);
  // A label longer than the picture is high (e.g. a space-time diagram of 10
  // frames) is cut to the picture instead of drawing outside it (issue 15: the
  // OpenCV ROI assertion of profile --frames 0:10).
  if (r.rows > img.rows || r.cols > img.cols) {
    const int rows = std::min(r.rows, img.rows), cols = std::min(r.cols, img.cols);
    r = r(cv::Rect((r.cols - cols) / 2, (r.rows - rows) / 2, cols, rows)).clone();
  }
  const int x0 = std::clamp(center.x - r.cols / 2, 0, img.cols - r.cols);
  const int y0 = std::clamp(center.y - r.rows / 2, 0, img.rows - r.rows);
  r.copyTo(img(cv::Rect(x0, y0, r.cols, r.rows)));
}

struct Axes {
  cv::Rect box;
  double x0, x1, y0, y1;
  cv::Point2d map(double x, double y) const {
    return {box.x + (x - x0) / (x1 - x0) * box.width,
            box.y + box.height - (y - y0) / (y1 - y0) * box.height};
  }
};

void draw_axes(cv::Mat& img, const Axes& ax, const std::string& title, const std::string& xl,
               const std::string& yl, bool grid) {
  const auto xt = nice_ticks(ax.x0, ax.x1), yt = nice_ticks(ax.y0, ax.y1);
  const double xs = xt.size() > 1 ? xt[1] - xt[0] : 1, ys = yt.size() > 1 ? yt[1] - yt[0] : 1;
  for (double t : xt) {
    if (t < ax.x0 - 1e-12 * std::fabs(xs) || t > ax.x1 + 1e-12 * std::fabs(xs)) continue;
    const auto p = ax.map(t, ax.y0);
    if (grid) cv::line(img, {int(p.x), ax.box.y}, {int(p.x), ax.box.y + ax.box.height}, kGrid, 1);
    cv::line(img, {int(p.x), ax.box.y + ax.box.height}, {int(p.x), ax.box.y + ax.box.height + 5}, kInk, 1);
    text(img, tick_text(t, xs), {int(p.x), ax.box.y + ax.box.height + 9}, 0.45, 0, -1);
  }
  for (double t : yt) {
    if (t < ax.y0 - 1e-12 * std::fabs(ys) || t > ax.y1 + 1e-12 * std::fabs(ys)) continue;
    const auto p = ax.map(ax.x0, t);
    if (grid) cv::line(img, {ax.box.x, int(p.y)}, {ax.box.x + ax.box.width, int(p.y)}, kGrid, 1);
    cv::line(img, {ax.box.x - 5, int(p.y)}, {ax.box.x, int(p.y)}, kInk, 1);
    text(img, tick_text(t, ys), {ax.box.x - 8, int(p.y)}, 0.45, 1, 0);
  }
  cv::rectangle(img, ax.box, kInk, 1);
  text(img, title, {ax.box.x + ax.box.width / 2, 12}, 0.6, 0, -1, kInk, 1);
  text(img, xl, {ax.box.x + ax.box.width / 2, img.rows - 10}, 0.55, 0, 1);
  vertical_text(img, yl, {16, ax.box.y + ax.box.height / 2}, 0.55);
}

}  // namespace

cv::Scalar palette(int i) {
  // Okabe & Ito (2008) colour-blind-safe palette, BGR.
  static const cv::Scalar kColors[] = {{178, 114, 0},  {0, 94, 213},   {115, 158, 0},
                                       {167, 121, 204}, {233, 180, 86}, {0, 159, 230},
                                       {66, 228, 240}, {0, 0, 0}};
  return kColors[((i % 8) + 8) % 8];
}

std::vector<double> nice_ticks(double lo, double hi, int target) {
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return {lo};
  const double raw = (hi - lo) / std::max(target, 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  std::vector<double> t;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step)
    t.push_back(std::fabs(v) < 1e-12 * step ? 0.0 : v);
  return t;
}

cv::Mat render(const LinePlot& plot) {
  cv::Mat img(plot.height_px, plot.width_px, CV_8UC3, kWhite);
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& s : plot.series) {
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      const double lo = s.band_low.empty() ? s.y[i] : std::min(s.y[i], s.band_low[i]);
      const double hi = s.band_high.empty() ? s.y[i] : std::max(s.y[i], s.band_high[i]);
      y0 = std::min(y0, lo);
      y1 = std::max(y1, hi);
    }
  }
  if (!std::isfinite(x0)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (plot.x_limits) std::tie(x0, x1) = *plot.x_limits;
  if (plot.y_limits) {
    std::tie(y0, y1) = *plot.y_limits;
  } else {
    const double pad = (y1 - y0) * 0.05;
    y0 -= pad;
    y1 += pad;
  }
  if (x1 <= x0) x1 = x0 + 1;
  if (y1 <= y0) y0 -= 0.5, y1 += 0.5;
  Axes ax{cv::Rect(80, 40, plot.width_px - 110, plot.height_px - 95), x0, x1, y0, y1};
  draw_axes(img, ax, plot.title, plot.x_label, plot.y_label, true);
  cv::Mat clip = img(ax.box);
  auto local = [&](double x, double y) {
    const auto p = ax.map(x, y);
    return cv::Point(static_cast<int>(std::lround((p.x - ax.box.x) * 16)),
                     static_cast<int>(std::lround((p.y - ax.box.y) * 16)));
  };
  int auto_color = 0;
  std::vector<cv::Scalar> colors;
  for (const auto& s : plot.series) colors.push_back(s.color[0] < 0 ? palette(auto_color++) : s.color);
  // Bands first (translucent), then lines on top.
  for (std::size_t k = 0; k < plot.series.size(); ++k) {
    const auto& s = plot.series[k];
    if (s.band_low.empty()) continue;
    std::vector<cv::Point> poly;
    for (std::size_t i = 0; i < s.x.size(); ++i) poly.push_back(local(s.x[i], s.band_high[i]));
    for (std::size_t i = s.x.size(); i-- > 0;) poly.push_back(local(s.x[i], s.band_low[i]));
    cv::Mat overlay = clip.clone();
    cv::fillPoly(overlay, std::vector<std::vector<cv::Point>>{poly}, colors[k], cv::LINE_AA, 4);
    cv::addWeighted(overlay, 0.25, clip, 0.75, 0, clip);
  }
  for (std::size_t k = 0; k < plot.series.size(); ++k) {
    const auto& s = plot.series[k];
    std::vector<cv::Point> line;
    auto flush = [&] {
      if (line.size() > 1)
        cv::polylines(clip, line, false, colors[k], s.thickness, cv::LINE_AA, 4);
      line.clear();
    };
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i]) || !std::isfinite(s.x[i])) {
        flush();
        continue;
      }
      line.push_back(local(s.x[i], s.y[i]));
      if (s.markers) cv::circle(clip, line.back(), 3 * 16, colors[k], -1, cv::LINE_AA, 4);
    }
    flush();
  }
  for (const auto& [xm, label] : plot.x_markers) {
    const auto p = ax.map(xm, y1);
    cv::line(img, {int(p.x), ax.box.y}, {int(p.x), ax.box.y + ax.box.height}, {90, 90, 90}, 1, cv::LINE_AA);
    text(img, label, {int(p.x) + 4, ax.box.y + 4}, 0.45, -1, -1, {90, 90, 90});
  }
  // Legend (top right inside the axes).
  int row = 0;
  for (std::size_t k = 0; k < plot.series.size(); ++k) {
    if (plot.series[k].label.empty()) continue;
    const cv::Point at(ax.box.x + ax.box.width - 230, ax.box.y + 18 + 20 * row++);
    cv::line(img, at, at + cv::Point(28, 0), colors[k], 3, cv::LINE_AA);
    text(img, plot.series[k].label, at + cv::Point(36, 0), 0.5, -1, 0);
  }
  return img;
}

cv::Rect heatmap_data_box(const Heatmap& map) {
  const int pw = map.max_width_px - 200, ph = map.max_height_px - 110;
  const double sx = static_cast<double>(pw) / map.cols, sy = static_cast<double>(ph) / map.rows;
  const int w = std::max(1, static_cast<int>(map.cols * std::min(sx, 4.0)));
  const int h = std::max(1, static_cast<int>(map.rows * std::min(sy, 4.0)));
  return {80, 45, w, h};
}

cv::Mat render(const Heatmap& map) {
  SHAKELAB_ASSERT(static_cast<int>(map.values.size()) == map.rows * map.cols);
  double vmin = std::numeric_limits<double>::infinity(), vmax = -vmin;
  for (float v : map.values)
    if (std::isfinite(v)) vmin = std::min<double>(vmin, v), vmax = std::max<double>(vmax, v);
  if (map.value_limits) std::tie(vmin, vmax) = *map.value_limits;
  if (!std::isfinite(vmin)) vmin = 0, vmax = 1;
  if (vmax <= vmin) vmax = vmin + 1;
  cv::Mat gray(map.rows, map.cols, CV_8U);
  for (int r = 0; r < map.rows; ++r)
    for (int c = 0; c < map.cols; ++c) {
      const float v = map.values[static_cast<std::size_t>(r) * map.cols + c];
      const double t = std::isfinite(v) ? std::clamp((v - vmin) / (vmax - vmin), 0.0, 1.0) : 0.0;
      gray.at<std::uint8_t>(map.y_down ? r : map.rows - 1 - r, c) = static_cast<std::uint8_t>(std::lround(t * 255));
    }
  cv::Mat colored;
  cv::applyColorMap(gray, colored, map.colormap < 0 ? cv::COLORMAP_VIRIDIS : map.colormap);
  // Missing values (NaN: masked, invalid, no data) are drawn light grey, never as
  // the lowest colour of the scale.
  for (int r = 0; r < map.rows; ++r)
    for (int c = 0; c < map.cols; ++c)
      if (!std::isfinite(map.values[static_cast<std::size_t>(r) * map.cols + c]))
        colored.at<cv::Vec3b>(map.y_down ? r : map.rows - 1 - r, c) = cv::Vec3b(215, 215, 215);
  // Fit the data into the allowed size (nearest-neighbour: pixels stay honest).
  const cv::Rect box = heatmap_data_box(map);
  const int w = box.width, h = box.height;
  cv::Mat img(h + 110, w + 200, CV_8UC3, kWhite);
  Axes ax{box, map.x_min, map.x_max, map.y_down ? map.y_max : map.y_min,
          map.y_down ? map.y_min : map.y_max};
  // Scaled straight into the picture (no separate scaled copy: fresh pages are the
  // dearest part of a small picture on a virtual machine, issue 14).
  cv::Mat data_area = img(ax.box);
  cv::resize(colored, data_area, cv::Size(w, h), 0, 0,
             (w < map.cols || h < map.rows) ? cv::INTER_AREA : cv::INTER_NEAREST);
  CV_Assert(data_area.data == img.ptr(ax.box.y) + 3 * ax.box.x);  // drawn in place, not reallocated
  // Axis ticks: for y_down the values grow downward.
  {
    const auto xt = nice_ticks(map.x_min, map.x_max);
    const double xs = xt.size() > 1 ? xt[1] - xt[0] : 1;
    for (double t : xt) {
      const int x = ax.box.x + static_cast<int>((t - map.x_min) / (map.x_max - map.x_min) * w);
      if (x < ax.box.x || x > ax.box.x + w) continue;
      cv::line(img, {x, ax.box.y + h}, {x, ax.box.y + h + 5}, kInk, 1);
      text(img, tick_text(t, xs), {x, ax.box.y + h + 9}, 0.45, 0, -1);
    }
    const auto yt = nice_ticks(map.y_min, map.y_max);
    const double ys = yt.size() > 1 ? yt[1] - yt[0] : 1;
    for (double t : yt) {
      const double f = (t - map.y_min) / (map.y_max - map.y_min);
      const int y = ax.box.y + static_cast<int>(map.y_down ? f * h : (1 - f) * h);
      if (y < ax.box.y || y > ax.box.y + h) continue;
      cv::line(img, {ax.box.x - 5, y}, {ax.box.x, y}, kInk, 1);
      text(img, tick_text(t, ys), {ax.box.x - 8, y}, 0.45, 1, 0);
    }
    for (const auto& [ym, label] : map.y_markers) {
      const double f = (ym - map.y_min) / (map.y_max - map.y_min);
      const int y = ax.box.y + static_cast<int>(map.y_down ? f * h : (1 - f) * h);
      if (y < ax.box.y || y > ax.box.y + h) continue;
      cv::line(img, {ax.box.x, y}, {ax.box.x + w, y}, kWhite, 1, cv::LINE_AA);
      text(img, label, {ax.box.x + w - 4, y - 3}, 0.45, 1, 1, kWhite);
    }
    cv::rectangle(img, ax.box, kInk, 1);
    text(img, map.title, {ax.box.x + w / 2, 14}, 0.6, 0, -1);
    text(img, map.x_label, {ax.box.x + w / 2, img.rows - 12}, 0.55, 0, 1);
    vertical_text(img, map.y_label, {16, ax.box.y + h / 2}, 0.55);
  }
  // Colour bar.
  const cv::Rect bar(ax.box.x + w + 30, ax.box.y, 22, h);
  // One colour-map call for the whole bar: cv::applyColorMap builds its 256-entry
  // table on every call, which per row (a few hundred calls) was most of the time of
  // a small PIV picture. Same rounding as cv::Scalar into CV_8U (saturate_cast).
  {
    cv::Mat ramp(std::max(h, 1), 1, CV_8U);
    for (int y = 0; y < h; ++y)
      ramp.at<std::uint8_t>(y, 0) = cv::saturate_cast<std::uint8_t>(255.0 * (h - 1 - y) / std::max(h - 1, 1));
    cv::Mat c;
    cv::applyColorMap(ramp, c, map.colormap < 0 ? cv::COLORMAP_VIRIDIS : map.colormap);
    for (int y = 0; y < h; ++y)
      cv::line(img, {bar.x, bar.y + y}, {bar.x + bar.width, bar.y + y}, c.at<cv::Vec3b>(y, 0), 1);
  }
  cv::rectangle(img, bar, kInk, 1);
  const auto vt = nice_ticks(vmin, vmax, 5);
  const double vs = vt.size() > 1 ? vt[1] - vt[0] : 1;
  for (double t : vt) {
    const int y = bar.y + static_cast<int>((1 - (t - vmin) / (vmax - vmin)) * h);
    text(img, tick_text(t, vs), {bar.x + bar.width + 5, y}, 0.42, -1, 0);
  }
  vertical_text(img, map.value_label, {img.cols - 14, bar.y + h / 2}, 0.5);
  return img;
}

namespace {
void write_png_with(const std::string& path, const cv::Mat& image, const std::vector<int>& params) {
  core::OutputFile out(path);
  std::string tmp = out.temp_path().string();
  if (out.temp_path().extension() != ".png") tmp += ".png";
  bool ok = false;
  try {
    ok = shakelab::vision::media::imwrite(tmp, image, params);
  } catch (const cv::Exception& e) {
    ok = false;
  }
  if (!ok) throw Error("cannot write PNG '" + path + "'" + core::space_note(tmp));
  if (tmp != out.temp_path().string()) std::filesystem::rename(tmp, out.temp_path());
  out.commit();
}
}  // namespace

// A one-pair `piv` picture (1181 x 572 RGB): 10.1 -> 7.3 CPU ms to encode, 356 ->
// 185 KB (libpng 1.6, zlib 1.2.13; a loop of 30 encodes under load). Unfiltered rows
// let deflate's matcher find the picture's repeated runs of whole pixels (white
// margins, flat colour-map bins, text), which SUB turns into other byte runs.
void write_png(const std::string& path, const cv::Mat& image) {
  write_png_with(path, image,
                 {cv::IMWRITE_PNG_COMPRESSION, 1, cv::IMWRITE_PNG_STRATEGY, cv::IMWRITE_PNG_STRATEGY_DEFAULT,
                  shakelab::vision::media::kImwritePngFilterNone, 1});
}

void write_frame_png(const std::string& path, const cv::Mat& image) { write_png_with(path, image, {}); }

}  // namespace shakelab::tools
