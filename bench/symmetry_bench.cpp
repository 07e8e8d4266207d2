// symmetry_bench: frames/s of the whole temporal-symmetry analysis on a 1016 x 1016
// movie against the `shakelab profile` pipeline, in the same run on the same file.
//
//   symmetry_bench [--frames N] [--repeats R] [--dir DIR]
//
// Writes a synthetic FFV1 movie (SyntheticBed: period-2 wave beside a gas, base
// moving at 27.3 Hz, 1000 fps) into DIR (default: a temporary directory), then times,
// R times alternately, best of each:
//   profile:  decode (prefetch thread) + strip_profile + ProfileStatistics + HDF5 append
//             (what `shakelab profile` does per frame)
//   symmetry: decode (prefetch thread) + SymmetryAnalyzer::add + finish()
//             (binarize, column signals, granular-bed signals over a 5 d window
//             in the container frame, ring buffer, similarity, spectra)
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "shakelab/vision/frame_sink.hpp"
#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/profile.hpp"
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

// The options of a granular run: 1 d columns, bed signals over a 5 d window, in
// the container frame (the base row of every frame given, as a simulation file or a
// base detector supplies it).
sv::SymmetryOptions granular_options(double fps) {
  sv::SymmetryOptions o;
  o.fps = fps;
  o.shake_hz = 27.3;
  o.column_px = 10;  // 1 d at 10 px/d
  o.grain_px = 10;
  o.bed_window_px = 50;
  return o;
}

Timing run_symmetry(const std::string& movie, const std::vector<double>& base_rows, std::string* summary) {
  const auto t0 = Clock::now();
  const double c0 = cpu_seconds();
  auto src = sv::prefetch(sv::open_movie(movie));
  const sv::SymmetryOptions o = granular_options(src->fps());
  sv::SymmetryAnalyzer a(o, src->width(), src->height());
  sv::Frame f;
  while (src->next(f)) a.add(f.pixels.view(), f.bit_depth, base_rows[static_cast<std::size_t>(f.index)]);
  const auto r = a.finish();
  *summary = sv::summarize(r, 10.0);
  return {seconds_since(t0), cpu_seconds() - c0};
}

// The analysis alone on frames already in memory (no decoding), frames/s.
double analysis_only_fps(const std::string& movie, int frames) {
  auto src = sv::open_movie(movie);
  std::vector<sv::Frame> in(static_cast<std::size_t>(std::min(frames, 60)));
  for (auto& f : in) src->next(f);
  const sv::SymmetryOptions o = granular_options(1000);
  sv::SymmetryAnalyzer a(o, in[0].width(), in[0].height());
  const auto t0 = Clock::now();
  for (int i = 0; i < frames; ++i) a.add(in[static_cast<std::size_t>(i) % in.size()].pixels.view(), 8, 960.0);
  return frames / seconds_since(t0);
}

double decode_only_fps(const std::string& movie) {
  const auto t0 = Clock::now();
  auto src = sv::open_movie(movie);
  sv::Frame f;
  std::int64_t n = 0;
  while (src->next(f)) ++n;
  return n / seconds_since(t0);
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
      std::fprintf(stderr, "usage: symmetry_bench [--frames N] [--repeats R] [--dir DIR]\n");
      return 2;
    }
  }
  if (dir.empty()) dir = (std::filesystem::temp_directory_path() / "shakelab_symmetry_bench").string();
  std::filesystem::create_directories(dir);
  const std::string movie = dir + "/bed1016.mkv";
  std::vector<double> base_rows;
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
      base_rows.push_back(bed.base_row(i / b.fps));
    }
    sink->commit();
  }
  std::printf("movie: %s, %d frames 1016x1016 8-bit FFV1, 1000 fps, f = 27.3 Hz (%.1f periods)\n", movie.c_str(),
              frames, frames * 27.3 / 1000);
  Timing bp, bs;
  std::string summary;
  for (int k = 0; k < repeats; ++k) {
    const Timing p = run_profile(movie, dir + "/profile.h5");
    const Timing q = run_symmetry(movie, base_rows, &summary);
    bp = {std::min(bp.wall_s, p.wall_s), std::min(bp.cpu_s, p.cpu_s)};
    bs = {std::min(bs.wall_s, q.wall_s), std::min(bs.cpu_s, q.cpu_s)};
  }
  std::printf("profile pipeline:  %8.1f frames/s wall, %6.2f ms CPU/frame (best of %d)\n", frames / bp.wall_s,
              1e3 * bp.cpu_s / frames, repeats);
  std::printf("symmetry analysis: %8.1f frames/s wall, %6.2f ms CPU/frame (best of %d)\n", frames / bs.wall_s,
              1e3 * bs.cpu_s / frames, repeats);
  std::printf("symmetry / profile: wall time %.2f, CPU time %.2f (goal: wall <= 2)\n", bs.wall_s / bp.wall_s,
              bs.cpu_s / bp.cpu_s);
  std::printf("decode only (one thread):      %8.1f frames/s\n", decode_only_fps(movie));
  std::printf("analysis only (frames in RAM): %8.1f frames/s\n", analysis_only_fps(movie, frames));
  std::printf("summary: %s\n", summary.c_str());
  std::filesystem::remove_all(dir);
  return 0;
}
