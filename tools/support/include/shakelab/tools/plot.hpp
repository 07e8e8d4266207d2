#pragma once
// Small, dependency-free (OpenCV drawing only) figures for the command-line tools:
// line plots with labelled axes, legends and shaded bands, and heat maps with a
// colour bar. Plotting is an output edge, so this header uses cv::Mat directly.
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

namespace shakelab::tools {

struct Series {
  std::vector<double> x, y;
  std::string label;
  cv::Scalar color{-1, -1, -1, -1};  // negative: next colour of the palette
  std::vector<double> band_low, band_high;  // optional shaded band (same length as x)
  int thickness = 2;
  bool markers = false;
};

struct LinePlot {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  std::optional<std::pair<double, double>> x_limits, y_limits;
  int width_px = 1000, height_px = 560;
  // Vertical marker lines (x position, label).
  std::vector<std::pair<double, std::string>> x_markers;
};

struct Heatmap {
  std::string title, x_label, y_label, value_label;
  // rows x cols values, row 0 drawn at the top when y_down, else at the bottom.
  std::vector<float> values;
  int rows = 0, cols = 0;
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;  // axis extent of the data
  bool y_down = true;
  std::optional<std::pair<double, double>> value_limits;  // default: data min/max
  int colormap = -1;  // a cv::ColormapTypes value; -1: viridis
  int max_width_px = 1400, max_height_px = 1000;
  std::vector<std::pair<double, std::string>> y_markers;  // horizontal lines
};

cv::Mat render(const LinePlot& plot);
cv::Mat render(const Heatmap& map);
// Where render(map) puts the data (the axes box), in pixels of the rendered image:
// for drawing aligned annotations (e.g. a per-column class bar) next to a heat map.
cv::Rect heatmap_data_box(const Heatmap& map);

// Palette colour i (BGR), distinguishable and colour-blind safe (Okabe-Ito).
cv::Scalar palette(int i);

// Axis ticks at 1, 2, 5 x 10^k spacing covering [lo, hi].
std::vector<double> nice_ticks(double lo, double hi, int target = 6);

// Write a PNG through a .partial file; throws shakelab::Error naming the path.
// write_png is for pictures (plots, fields, maps: large flat-colour areas): rows
// unfiltered, zlib level 1 with the default strategy, which is ~30 % cheaper to
// encode than OpenCV's default (SUB filter, level 1, RLE) and half the file size
// for such pictures (docs/benchmarks.md, "Start-up (session 9)"). write_frame_png
// is for image data (piv-synth's frames): OpenCV's default encoding. Both store the
// pixels exactly.
void write_png(const std::string& path, const cv::Mat& image);
void write_frame_png(const std::string& path, const cv::Mat& image);

}  // namespace shakelab::tools
