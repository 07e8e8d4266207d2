// piv_bench: speed of the PIV analysis against the FFT work it needs, on 1 and 2
// threads, and a speed-vs-accuracy table over settings (docs/benchmarks.md, PIV).
//
//   piv_bench [--reps N] [--size PX] [--chart docs/images/piv_speed_accuracy.png] [--speed-only]
//   piv_bench --profile N [--dump FILE]   (N one-thread analyses of the speed pair, for perf)
//
// Speed: one 1024x1024 synthetic pair (Gaussian particles 2.8 px, 0.05 /px^2,
// noise 1 % of full scale, convection rolls of 4 px), 64 -> 32 -> 16 px, 50 %
// overlap, deformation (B-spline), 3-point Gaussian. The floor runs, in the same
// process and thread count, the forward transforms of both windows, the spectrum
// product and the inverse transform for every window of one pass per window size
// (issue 14's floor), and also for every pass actually run (repeats of the last
// size included), and nothing else. Times are the best of N runs.
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include "shakelab/piv/analysis.hpp"
#include "shakelab/piv/evaluate.hpp"
#include "shakelab/piv/synthetic_flow.hpp"
#include "shakelab/tools/plot.hpp"

namespace sp = shakelab::piv;

namespace {

// Best of `reps` runs after a warm-up: on a shared machine the minimum is the
// least disturbed estimate of the cost (other engineers' builds share the cores).
struct Timing {
  double wall_ms = 1e300, cpu_ms = 1e300;  // best wall time; best process CPU time (all threads)
};

template <class F>
Timing best_of(int reps, const F& f) {
  Timing best;
  f();  // warm-up (page faults, caches)
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    f();
    const double cpu = 1e3 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
    best.wall_ms = std::min(best.wall_ms, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    best.cpu_ms = std::min(best.cpu_ms, cpu);
  }
  return best;
}

// Two things timed in turns (f, g, f, g, ...), best of `reps` each: on a shared
// machine the load changes from second to second, and timing all of one and then all
// of the other let the two minima come from differently loaded periods (ratios moved
// by 0.1-0.2 between runs); in turns, both minima are sampled over the same periods.
template <class F, class G>
std::pair<Timing, Timing> best_of_alternating(int reps, const F& f, const G& g) {
  Timing bf, bg;
  f();
  g();
  for (int r = 0; r < reps; ++r)
    for (int k = 0; k < 2; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const std::clock_t c0 = std::clock();
      if (k == 0) f(); else g();
      const double cpu = 1e3 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
      const double wall = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      Timing& b = k == 0 ? bf : bg;
      b.wall_ms = std::min(b.wall_ms, wall);
      b.cpu_ms = std::min(b.cpu_ms, cpu);
    }
  return {bf, bg};
}

template <class F>
double best_ms(int reps, const F& f) {
  return best_of(reps, f).wall_ms;
}

struct Pair {
  sp::FloatImage a, b;
  sp::FlowOptions flow;
};

Pair make_pair(const sp::FlowOptions& flow, int size, std::uint64_t seed) {
  sp::ParticleOptions po;
  po.width_px = po.height_px = size;
  po.diameter_px = 2.8;
  po.density_per_px2 = 0.05;
  po.noise_sigma = 0.01;
  po.seed = seed;
  const auto p = sp::render_pair(flow, po);
  Pair out;
  sp::to_float(p.a.view(), p.bit_depth, out.a);
  sp::to_float(p.b.view(), p.bit_depth, out.b);
  out.flow = flow;
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 5, size = 1024;
  std::string chart;
  bool speed_only = false;
  int profile_loops = 0;  // --profile N: N one-thread analyses of the speed pair and nothing else (for perf)
  std::string dump;       // --dump FILE (with --profile): the field as text, u v flag per vector, to compare builds
  int iterations = -1;    // --iterations N (with --profile): final_iterations (default: the option's default)
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--reps" && i + 1 < argc) reps = std::atoi(argv[++i]);
    else if (a == "--size" && i + 1 < argc) size = std::atoi(argv[++i]);
    else if (a == "--chart" && i + 1 < argc) chart = argv[++i];
    else if (a == "--speed-only") speed_only = true;
    else if (a == "--profile" && i + 1 < argc) profile_loops = std::atoi(argv[++i]);
    else if (a == "--dump" && i + 1 < argc) dump = argv[++i];
    else if (a == "--iterations" && i + 1 < argc) iterations = std::atoi(argv[++i]);
    else {
      std::fprintf(stderr, "usage: piv_bench [--reps N] [--size PX] [--chart FILE.png] [--speed-only] [--profile N [--dump FILE]]\n");
      return 2;
    }
  }
  sp::FlowOptions rolls;
  rolls.kind = sp::FlowKind::kRolls;
  rolls.rolls = 4;
  rolls.roll_amplitude_px = 4.0;
  const Pair speed_pair = make_pair(rolls, size, 1);
  if (profile_loops > 0) {
    sp::PivOptions o;
    o.threads = 1;
    if (iterations >= 0) o.final_iterations = iterations;
    const sp::PivAnalyzer piv(o);
    sp::PivWorkspace ws;
    sp::PivSummary s;
    sp::VectorField f;
    for (int r = 0; r < profile_loops; ++r) f = piv.analyze(speed_pair.a, speed_pair.b, nullptr, &s, &ws);
    if (!dump.empty()) {
      std::FILE* out = std::fopen(dump.c_str(), "w");
      if (!out) return 1;
      for (std::size_t i = 0; i < f.size(); ++i)
        std::fprintf(out, "%.9g %.9g %d %.9g %.9g\n", f.u[i], f.v[i], static_cast<int>(f.flag[i]), f.peak_ratio[i], f.correlation[i]);
      std::fclose(out);
    }
    const auto e = sp::compare_to_flow(f, rolls, size, size, 32);
    std::printf("rms error vs truth %.5f px, bias u %+.5f\n", e.rms, e.bias_u);
    std::printf("profile: %d analyses, %d passes each, last change %.4f px\n", profile_loops, s.passes_run, s.last_change_px);
    return 0;
  }

  std::printf("## speed: %dx%d pair, 64-32-16 px, overlap 0.5, deformation, best of %d\n\n", size, size, reps);
  // Two floors: the (one pass per window size: 961 x 64^2, 3969 x 32^2,
  // 16129 x 16^2 for 1024^2) and the FFT work of the passes actually run (repeats
  // of the last size included). The goal is stated against the first.
  std::printf("| threads | analysis ms/pair (wall) | analysis CPU ms | floor ms (wall) | floor CPU ms | "
              "**analysis / floor (CPU)** | analysis / floor (wall) | passes run | floor of passes run CPU ms | "
              "analysis / that (CPU) |\n|---|---|---|---|---|---|---|---|---|---|\n");
  double t_one = 0;
  for (int threads : {1, 2}) {
    sp::PivOptions o;
    o.threads = threads;
    const sp::PivAnalyzer piv(o);
    sp::PivSummary s;
    sp::PivWorkspace ws;  // reused from pair to pair, as the CLI does
    // The analysis and the floor in turns (best_of_alternating).
    const auto [t, f] = best_of_alternating(
        reps, [&] { piv.analyze(speed_pair.a, speed_pair.b, nullptr, &s, &ws); }, [&] { piv.fft_only(size, size, 0); });
    const int repeats = s.passes_run - static_cast<int>(o.windows_px.size());
    const Timing fr = repeats > 0 ? best_of(reps, [&] { piv.fft_only(size, size, repeats); }) : f;
    if (threads == 1) t_one = t.wall_ms;
    std::printf("| %d | %.1f | %.1f | %.1f | %.1f | **%.2f** | %.2f | %d | %.1f | %.2f |\n", threads, t.wall_ms, t.cpu_ms,
                f.wall_ms, f.cpu_ms, t.cpu_ms / f.cpu_ms, t.wall_ms / f.wall_ms, s.passes_run, fr.cpu_ms,
                t.cpu_ms / fr.cpu_ms);
    if (threads == 2) std::printf("\nspeed-up 2 threads vs 1 (wall): %.2fx\n", t_one / t.wall_ms);
  }
  {
    // The floor per window size (one thread), to see where the FFT work is.
    std::printf("\nfloor per size, 1 thread, CPU ms:");
    for (int n : {64, 32, 16}) {
      sp::PivOptions o;
      o.threads = 1;
      o.windows_px = {n};
      const sp::PivAnalyzer piv(o);
      std::printf(" %d px %.1f;", n, best_of(reps, [&] { piv.fft_only(size, size, 0); }).cpu_ms);
    }
    std::printf("\n");
  }

  if (speed_only) return 0;

  // Speed vs accuracy: a Lamb-Oseen vortex (peak 6 px) and a uniform 3.3, -1.7 px shift.
  sp::FlowOptions vortex;
  vortex.kind = sp::FlowKind::kLambOseen;
  vortex.vortex_peak_px = 6.0;
  vortex.vortex_core_px = size / 12.0;
  sp::FlowOptions uni;
  uni.u_px = 3.3;
  uni.v_px = -1.7;
  const Pair pv = make_pair(vortex, size, 2), pu = make_pair(uni, size, 3);
  struct Setting {
    std::string name, short_name;
    sp::PivOptions opt;
  };
  std::vector<Setting> settings;
  {
    sp::PivOptions o;
    o.windows_px = {32};
    o.final_iterations = 0;
    settings.push_back({"single pass 32", "single pass 32", o});
    o = {};
    o.deform = false;
    settings.push_back({"64-32-16, window offset, no deformation", "64-32-16 offset", o});
    o = {};
    o.interpolation = sp::Interpolation::kBicubic;
    settings.push_back({"64-32-16, deformation (bicubic), gauss3", "deform bicubic", o});
    for (auto m : {sp::SubpixelMethod::kGauss3, sp::SubpixelMethod::kGauss2d, sp::SubpixelMethod::kParabolic,
                   sp::SubpixelMethod::kCentroid}) {
      o = {};
      o.subpixel = m;
      settings.push_back({std::string("64-32-16, deformation (B-spline), ") + sp::to_string(m) +
                              (m == sp::SubpixelMethod::kGauss3 ? " (default)" : ""),
                          std::string("deform B-spline ") + sp::to_string(m), o});
    }
  }
  std::printf("\n## speed vs accuracy: %dx%d pairs, noise 1 %%, 1 thread, border 32 px excluded\n\n", size, size);
  std::printf("| setting | ms/pair (vortex) | vortex RMS px | vortex >0.5 px | uniform bias u px | uniform RMS px |\n");
  std::printf("|---|---|---|---|---|---|\n");
  shakelab::tools::LinePlot plot;
  plot.title = "PIV speed vs accuracy (" + std::to_string(size) + " px pair, Lamb-Oseen vortex, 1 thread)";
  plot.x_label = "time per pair (ms, best of runs)";
  plot.y_label = "RMS error of the vector (px)";
  plot.width_px = 1100;
  double tmax = 0, emax = 0;
  for (const auto& st : settings) {
    auto o = st.opt;
    o.threads = 1;
    const sp::PivAnalyzer piv(o);
    sp::VectorField fv;
    sp::PivWorkspace ws;
    const double t = best_ms(std::max(1, reps / 2), [&] { fv = piv.analyze(pv.a, pv.b, nullptr, nullptr, &ws); });
    const auto ev = sp::compare_to_flow(fv, vortex, size, size, 32);
    const auto eu = sp::compare_to_flow(piv.analyze(pu.a, pu.b), uni, size, size, 32);
    std::printf("| %s | %.1f | %.4f | %.4f | %+.4f | %.4f |\n", st.name.c_str(), t, ev.rms, ev.fraction_bad, eu.bias_u,
                eu.rms);
    shakelab::tools::Series s;
    s.label = st.short_name;
    s.x = {t};
    s.y = {ev.rms};
    tmax = std::max(tmax, t);
    emax = std::max(emax, ev.rms);
    s.markers = true;
    s.thickness = 1;
    plot.series.push_back(s);
  }
  plot.x_limits = std::make_pair(0.0, 1.1 * tmax);
  plot.y_limits = std::make_pair(0.0, 1.15 * emax);
  if (!chart.empty()) {
    shakelab::tools::write_png(chart, shakelab::tools::render(plot));
    std::printf("\nchart: %s\n", chart.c_str());
  }
  return 0;
}
