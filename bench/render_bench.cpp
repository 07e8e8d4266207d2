// Renderer benchmark (issue 5): rendered frames per second for 1016 x 1016 frames
// with about 2000 spheres, and rendering + analysing a simulation file against
// analysing the same movie read from disk (lossless FFV1 .mkv). The analysis is what
// `shakelab profile --binarize` does per frame: Otsu binarization and a strip profile.
// Both inputs go through vision::prefetch, as in the tools, so frame production
// (rendering or decoding) overlaps the analysis on a second core.
//
// Run: build/release/bench/render_bench [--benchmark_min_time=2]
// Scratch files go to $SHAKELAB_BENCH_DIR (default /tmp/shakelab_render_bench).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>

#include "make_sim_file.hpp"
#include "shakelab/sim/render.hpp"
#include "shakelab/vision/binarize.hpp"
#include "shakelab/vision/frame_sink.hpp"
#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/profile.hpp"

namespace {

namespace fs = std::filesystem;
using namespace shakelab;

constexpr int kFrames = 60;
constexpr int kSize = 1016;

struct Fixture {
  std::string sim_path, movie_path;
  sim::RenderOptions render;
  std::size_t particles = 0;
  Fixture() {
    const char* env = std::getenv("SHAKELAB_BENCH_DIR");
    const fs::path dir = env ? fs::path(env) : fs::path("/tmp/shakelab_render_bench");
    fs::create_directories(dir);
    sim_path = (dir / "bed2000.h5").string();
    movie_path = (dir / "bed2000.mkv").string();
    test::BedSpec b;
    b.box.frames = kFrames;
    b.box.height_d = 90;
    b.bed_rows = 30;  // 50 columns x 30 = 1500 bed spheres
    b.gas = 500;
    b.box.shake_hz = 27.3;
    const auto data = test::make_bed_data(b);
    particles = data.species.size();
    test::write_sim_file(sim_path, b.box, data);
    render.height_px = kSize;  // width 1016 by default: 10 px per diameter
    sim::SimRenderer r(sim_path, render);
    auto sink = vision::open_frame_sink(movie_path, kSize, kSize, r.fps());
    vision::Image<std::uint8_t> img;
    for (int f = 0; f < kFrames; ++f) {
      r.render(f, img);
      sink->write(img.view());
    }
    sink->commit();
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

void render_frames(benchmark::State& state, bool binary) {
  auto opt = fixture().render;
  opt.binary = binary;
  sim::SimRenderer r(fixture().sim_path, opt);
  vision::Image<std::uint8_t> img;
  std::int64_t f = 0;
  for (auto _ : state) {
    r.render(f++ % kFrames, img);
    benchmark::DoNotOptimize(img.data());
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["spheres"] = static_cast<double>(fixture().particles);
  state.counters["width"] = img.width();
  state.counters["height"] = img.height();
}

void BM_RenderFrame(benchmark::State& state) { render_frames(state, false); }
void BM_RenderFrameBinary(benchmark::State& state) { render_frames(state, true); }

// All frames of a source through the analysis; items = frames.
void analyse(benchmark::State& state, bool rendered) {
  const vision::Strip strip{800, 840};
  std::vector<float> prof(kSize);
  vision::Image<std::uint8_t> bin;
  vision::BinarizeOptions bo;
  std::int64_t frames = 0;
  for (auto _ : state) {
    std::unique_ptr<vision::FrameSource> src =
        rendered ? std::make_unique<sim::RenderedSource>(fixture().sim_path, vision::SourceOptions{}, fixture().render)
                 : vision::open_movie(fixture().movie_path);
    src = vision::prefetch(std::move(src));
    vision::Frame f;
    while (src->next(f)) {
      vision::binarize(f.pixels.view(), f.bit_depth, bo, bin);
      vision::strip_profile(bin.view(), strip, 1.0f / 255.0f, prof.data());
      benchmark::DoNotOptimize(prof.data());
      ++frames;
    }
  }
  state.SetItemsProcessed(frames);
}

void BM_AnalyseSimulationRendered(benchmark::State& state) { analyse(state, true); }
void BM_AnalyseMovieFromDisk(benchmark::State& state) { analyse(state, false); }

BENCHMARK(BM_RenderFrame)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderFrameBinary)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_AnalyseSimulationRendered)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_AnalyseMovieFromDisk)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
