// shakelab segregation run.h5 --plot seg.png: segregation indices delta_x(t),
// delta_z(t) and the energy ratio E_s/E_g(t) of a simulation run, as in the
// study's figure (two panels sharing the time axis, in drive periods).
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>

#include "common.hpp"
#include "shakelab/vision/error.hpp"
#include "shakelab/sim/sim_file.hpp"
#include "shakelab/tools/plot.hpp"

namespace shakelab::tools {
namespace {

struct SegregationOpts {
  std::string input, plot, series = "period", title;
};

Series series(const std::vector<double>& x, const std::vector<double>& y, const char* label) {
  Series s;
  s.x = x;
  s.y = y;
  s.label = label;
  return s;
}

double mean_last_half(const std::vector<double>& v) {
  double s = 0;
  int n = 0;
  for (std::size_t i = v.size() / 2; i < v.size(); ++i)
    if (std::isfinite(v[i])) {
      s += v[i];
      ++n;
    }
  return n ? s / n : std::nan("");
}

void run_segregation(const SegregationOpts& o) {
  const sim::SimSeries ser = sim::read_series(o.input, o.series, "--series");
  const auto& t = ser.column("time_s");
  const auto &dx = ser.column("delta_x"), &dz = ser.column("delta_z"), &er = ser.column("energy_ratio");
  if (t.empty()) throw Error("'" + o.input + "': " + ser.group() + " is empty (no period completed)");
  const double f = ser.shake_hz;
  std::vector<double> x(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) x[i] = t[i] * f;
  std::printf("%s: %zu rows; last-half means: delta_x = %.3f, delta_z = %.3f, E_s/E_g = %.3f\n", o.input.c_str(),
              t.size(), mean_last_half(dx), mean_last_half(dz), mean_last_half(er));
  if (o.plot.empty()) return;
  LinePlot top, bottom;
  top.title = o.title.empty() ? "Segregation indices (" + o.input + ", Gamma = " +
                                    std::to_string(ser.gamma).substr(0, 5) + ")"
                              : o.title;
  top.x_label = "time (drive periods)";
  top.y_label = "segregation index";
  top.y_limits = std::make_pair(0.0, 1.0);
  top.series.push_back(series(x, dx, "delta_x (along the cell)"));
  top.series.push_back(series(x, dz, "delta_z (vertical)"));
  bottom.title = "Energy partition";
  bottom.x_label = "time (drive periods)";
  bottom.y_label = "E_s / E_g";
  bottom.series.push_back(series(x, er, "E_s / E_g"));
  top.height_px = bottom.height_px = 420;
  cv::Mat a = render(top), b = render(bottom), out;
  cv::vconcat(a, b, out);
  write_png(o.plot, out);
  std::fprintf(stderr, "segregation: plot -> %s\n", o.plot.c_str());
}

}  // namespace

void add_segregation_command(CLI::App& app) {
  auto o = std::make_shared<SegregationOpts>();
  auto* cmd = app.add_subcommand("segregation",
                                 "Plot delta_x(t), delta_z(t) and E_s/E_g(t) of a simulation file (shakelab simulate)");
  cmd->add_option("input", o->input, "Simulation HDF5 file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--plot", o->plot, "Figure (PNG); without it only the summary is printed");
  cmd->add_option("--series", o->series, "Which time series: 'period' (once per period) or 'sampled'")
      ->capture_default_str();
  cmd->add_option("--title", o->title, "Title of the upper panel");
  cmd->callback([o] { run_segregation(*o); });
}

}  // namespace shakelab::tools
