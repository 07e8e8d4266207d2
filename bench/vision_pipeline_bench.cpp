// Movie pipeline benchmark: decoding alone vs decode + binarize + strip profile,
// on a generated 1016x1016 8-bit movie (issue 2). Prints a Markdown table.
//
//   build/release/bench/vision_pipeline_bench [frames=300] [codec=ffv1|mjpeg]
//
// The ratio (pipeline time / decode time) is measured in one run, so machine
// noise largely cancels. The pipeline decodes on a background thread
// (vision::prefetch) while the main thread analyses, as `shakelab profile` does.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <opencv2/videoio.hpp>
#include <string>
#include <vector>

#include "shakelab/vision/binarize.hpp"
#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/profile.hpp"
#include "shakelab/vision/synthetic.hpp"

namespace sv = shakelab::vision;
using Clock = std::chrono::steady_clock;

namespace {
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

void make_movie(const std::string& path, int frames, int fourcc) {
  sv::SyntheticBedOptions o;
  o.width_px = 1016;
  o.height_px = 1016;
  o.diameter_px = 10.16;  // 100 d across the frame
  o.amplitude_px = 30;
  o.base_rest_row = 950;
  o.gas_particles = 600;
  o.gas_speed_px_per_frame = 3;
  o.noise_sigma = 2.0;
  sv::SyntheticBed bed(o);
  cv::VideoWriter w(path, cv::CAP_FFMPEG, fourcc, 1000.0, cv::Size(1016, 1016), false);
  sv::Image<std::uint8_t> img;
  for (int i = 0; i < frames; ++i) {
    bed.render(i, img);
    w.write(cv::Mat(1016, 1016, CV_8U, img.data()));
  }
}

struct Timing {
  double seconds;
  std::int64_t frames;
  double checksum;
};

Timing decode_only(const std::string& path) {
  const auto t0 = Clock::now();
  auto src = sv::open_movie(path);
  sv::Frame f;
  std::int64_t n = 0;
  double sum = 0;
  while (src->next(f)) {
    sum += f.pixels(500, 500);
    ++n;
  }
  return {seconds_since(t0), n, sum};
}

Timing pipeline(const std::string& path, bool threaded) {
  const auto t0 = Clock::now();
  auto src = sv::open_movie(path);
  if (threaded) src = sv::prefetch(std::move(src));
  sv::Frame f;
  sv::Image<std::uint8_t> bin;
  std::vector<float> raw(1016), solid(1016);
  sv::ProfileStatistics stats(1016);
  std::int64_t n = 0;
  const sv::Strip strip{920, 940};
  while (src->next(f)) {
    sv::binarize(f.pixels.view(), f.bit_depth, {}, bin);
    sv::strip_profile(bin.view(), strip, 1.0f / 255.0f, solid.data());
    sv::strip_profile(f.pixels.view(), strip, 1.0f / 255.0f, raw.data());
    stats.add(raw.data());
    ++n;
  }
  return {seconds_since(t0), n, stats.mean()[500]};
}
}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::atoi(argv[1]) : 300;
  const std::string codec = argc > 2 ? argv[2] : "ffv1";
  const int fourcc = codec == "mjpeg" ? cv::VideoWriter::fourcc('M', 'J', 'P', 'G') : cv::VideoWriter::fourcc('F', 'F', 'V', '1');
  const auto path = (std::filesystem::temp_directory_path() / ("shakelab_bench_pipeline." + std::string(codec == "mjpeg" ? "avi" : "mkv"))).string();
  std::fprintf(stderr, "generating %d frames 1016x1016 (%s) ...\n", frames, codec.c_str());
  make_movie(path, frames, fourcc);
  // Warm the page cache, then alternate the runs to share the noise.
  decode_only(path);
  double dec = 1e30, seq = 1e30, par = 1e30;
  for (int rep = 0; rep < 3; ++rep) {
    dec = std::min(dec, decode_only(path).seconds);
    seq = std::min(seq, pipeline(path, false).seconds);
    par = std::min(par, pipeline(path, true).seconds);
  }
  std::printf("| %s, %d frames 1016x1016 8-bit | time (s) | frames/s | vs decode |\n|---|---|---|---|\n", codec.c_str(), frames);
  std::printf("| decode only (1 thread) | %.3f | %.1f | 1.00 |\n", dec, frames / dec);
  std::printf("| decode + binarize + profile, 1 thread | %.3f | %.1f | %.2f |\n", seq, frames / seq, seq / dec);
  std::printf("| decode + binarize + profile, decode on 2nd thread | %.3f | %.1f | %.2f |\n", par, frames / par, par / dec);
  std::filesystem::remove(path);
  return 0;
}
