// patterns_bench: time per frame of the pattern labelling (issue 11) against the
// `profile` and `symmetry` pipelines, in the same run on the same 1016 x 1016 movie.
//
//   patterns_bench [--frames N] [--repeats R] [--dir DIR]
//
// Writes a synthetic FFV1 movie (SyntheticBed: period-2 wave beside a gas, base
// moving at 27.3 Hz, 1000 fps) into DIR (default: a temporary directory), then times,
// R times alternately, best of each:
//   profile:  decode (prefetch thread) + strip_profile + ProfileStatistics + HDF5 append
//             (what `shakelab profile` does per frame)
//   symmetry: decode (prefetch thread) + SymmetryAnalyzer::add + finish()
//             (binarize, column signals, ring buffer, similarity, spectra)
//   patterns: decode (prefetch thread) + PatternAnalyzer::add (the symmetry analysis,
//             binarize, container-frame profiles) + the mean image (as the command
//             draws it) + finish() with a 2-roll mean velocity field
//   patterns, line-density profiles: the same with the depth-aware Leidenfrost
//             measures of deep cells (ProfileAccumulatorOptions::line_density:
//             -ln(1 - c) per column and height bin per frame, and the coverage by
//             drive phase for the phase-resolved peak density; docs/patterns.md)
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "shakelab/vision/frame_sink.hpp"
#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/patterns.hpp"
#include "shakelab/vision/profile.hpp"
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include "shakelab/vision/symmetry.hpp"
#include "shakelab/vision/synthetic.hpp"

namespace sv = shakelab::vision;
using Clock = std::chrono::steady_clock;

namespace {

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Process CPU time (all threads: the prefetch decoder too). On a shared, loaded
// machine the CPU cost per frame is steadier than wall time.
double cpu_seconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }
struct Timing {
  double wall_s = 1e300, cpu_s = 1e300;
};

Timing run_profile(const std::string& movie, const std::string& h5_path) {
  const auto t0 = Clock::now();
  const double c0 = cpu_seconds();
  auto src = sv::prefetch(sv::open_movie(movie));
  sv::H5Writer h5(h5_path);
  const int w = src->width();
  sv::H5Appender<float> app(h5, "/profile/intensity", {static_cast<hsize_t>(w)});
  sv::ProfileStatistics stats(w);
  std::vector<float> row(static_cast<std::size_t>(w));
  const sv::Strip strip{src->height() - 120, src->height() - 60};
  sv::Frame f;
  while (src->next(f)) {
    sv::strip_profile(f.pixels.view(), strip, static_cast<float>(1.0 / f.max_level()), row.data());
    app.append(row.data());
    stats.add(row.data());
  }
  h5.close();
  return {seconds_since(t0), cpu_seconds() - c0};
}

Timing run_symmetry(const std::string& movie, std::string* summary) {
  const auto t0 = Clock::now();
  const double c0 = cpu_seconds();
  auto src = sv::prefetch(sv::open_movie(movie));
  sv::SymmetryOptions o;
  o.fps = src->fps();
  o.shake_hz = 27.3;
  o.column_px = 10;  // 1 d at 10 px/d
  sv::SymmetryAnalyzer a(o, src->width(), src->height());
  sv::Frame f;
  while (src->next(f)) a.add(f.pixels.view(), f.bit_depth);
  const auto r = a.finish();
  *summary = sv::summarize(r, 10.0);
  return {seconds_since(t0), cpu_seconds() - c0};
}

Timing run_patterns(const std::string& movie, const sv::SyntheticBed& bed, bool line_profiles, std::string* summary) {
  const auto t0 = Clock::now();
  const double c0 = cpu_seconds();
  auto src = sv::prefetch(sv::open_movie(movie));
  sv::PatternAnalysisOptions o;
  o.symmetry.fps = src->fps();
  o.symmetry.shake_hz = 27.3;
  o.symmetry.column_px = 10;
  o.patterns.diameter_px = 10;
  o.profile.line_density = line_profiles;
  sv::PatternAnalyzer a(o, src->width(), src->height());
  cv::Mat sum(src->height(), src->width(), CV_32F, cv::Scalar(0));  // float: enough for a picture
  sv::Frame f;
  while (src->next(f)) {
    a.add(f.pixels.view(), f.bit_depth, bed.base_row(f.index / 1000.0));
    cv::accumulate(cv::Mat(f.height(), f.width(), CV_16U, f.pixels.row(0)), sum);
  }
  // Two rolls over the cell, 64 x 16 grid (a PIV mean field at 16 px steps).
  sv::MeanFlow flow;
  const int nx = 64, nz = 16;
  for (int i = 0; i < nx; ++i) flow.x_px.push_back((i + 0.5) * 1016.0 / nx);
  for (int k = 0; k < nz; ++k) flow.z_px.push_back((k + 0.5) * 256.0 / nz);
  const double kx = 2 * std::numbers::pi / 1016.0, kz = std::numbers::pi / 256.0;
  for (int k = 0; k < nz; ++k)
    for (int i = 0; i < nx; ++i) {
      flow.vx.push_back(static_cast<float>(300 * std::sin(kx * flow.x_px[i]) * std::cos(kz * flow.z_px[k])));
      flow.vz.push_back(static_cast<float>(-300 * kx / kz * std::cos(kx * flow.x_px[i]) * std::sin(kz * flow.z_px[k])));
      flow.valid.push_back(1);
    }
  const auto r = a.finish(flow);
  *summary = sv::summarize(r, 10.0);
  return {seconds_since(t0), cpu_seconds() - c0};
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 400, repeats = 3;
  std::string dir;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--frames") frames = std::atoi(argv[i + 1]);
    else if (a == "--repeats") repeats = std::atoi(argv[i + 1]);
    else if (a == "--dir") dir = argv[i + 1];
    else {
      std::fprintf(stderr, "usage: patterns_bench [--frames N] [--repeats R] [--dir DIR]\n");
      return 2;
    }
  }
  if (dir.empty()) dir = (std::filesystem::temp_directory_path() / "shakelab_patterns_bench").string();
  std::filesystem::create_directories(dir);
  const std::string movie = dir + "/bed1016.mkv";
  {
    sv::SyntheticBedOptions b;
    b.width_px = 1016;
    b.height_px = 1016;
    b.diameter_px = 10;
    b.amplitude_px = 30;
    b.base_rest_row = 960;
    b.gas_particles = 400;
    b.gas_speed_px_per_frame = 3;
    b.noise_sigma = 0;  // rendering speed only; the analysis cost does not depend on it
    sv::SyntheticBed bed(b);
    auto sink = sv::open_frame_sink(movie, b.width_px, b.height_px, b.fps);
    sv::Image<std::uint8_t> img;
    for (int i = 0; i < frames; ++i) {
      bed.render(i, img);
      sink->write(img.view());
    }
    sink->commit();
  }
  std::printf("movie: %s, %d frames 1016x1016 8-bit FFV1, 1000 fps, f = 27.3 Hz (%.1f periods)\n", movie.c_str(),
              frames, frames * 27.3 / 1000);
  sv::SyntheticBedOptions bo;  // same geometry as the movie: the base row per frame is the truth
  bo.width_px = 1016;
  bo.height_px = 1016;
  bo.amplitude_px = 30;
  bo.base_rest_row = 960;
  const sv::SyntheticBed truth(bo);
  Timing bp, bs, bq, bl;
  std::string summary, psummary, lsummary;
  for (int k = 0; k < repeats; ++k) {
    const Timing p = run_profile(movie, dir + "/profile.h5");
    const Timing q = run_symmetry(movie, &summary);
    const Timing t = run_patterns(movie, truth, false, &psummary);
    const Timing l = run_patterns(movie, truth, true, &lsummary);
    bp = {std::min(bp.wall_s, p.wall_s), std::min(bp.cpu_s, p.cpu_s)};
    bs = {std::min(bs.wall_s, q.wall_s), std::min(bs.cpu_s, q.cpu_s)};
    bq = {std::min(bq.wall_s, t.wall_s), std::min(bq.cpu_s, t.cpu_s)};
    bl = {std::min(bl.wall_s, l.wall_s), std::min(bl.cpu_s, l.cpu_s)};
  }
  for (auto [name, t] : {std::pair{"profile ", bp}, std::pair{"symmetry", bs}, std::pair{"patterns", bq},
                         std::pair{"patterns, line-density profiles", bl}})
    std::printf("%s: %6.2f ms wall/frame, %6.2f ms CPU/frame (best of %d)\n", name, 1e3 * t.wall_s / frames,
                1e3 * t.cpu_s / frames, repeats);
  std::printf("patterns / symmetry: wall %.2f, CPU %.2f (goal <= 1.5); patterns / profile: wall %.2f, CPU %.2f\n",
              bq.wall_s / bs.wall_s, bq.cpu_s / bs.cpu_s, bq.wall_s / bp.wall_s, bq.cpu_s / bp.cpu_s);
  std::printf("line-density profiles / coverage profiles (patterns): wall %.3f, CPU %.3f\n", bl.wall_s / bq.wall_s,
              bl.cpu_s / bq.cpu_s);
  std::printf("symmetry: %s\npatterns: %s\npatterns, line-density profiles: %s\n", summary.c_str(), psummary.c_str(),
              lsummary.c_str());
  std::filesystem::remove_all(dir);
  return 0;
}
