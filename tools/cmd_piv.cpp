// shakelab piv MOVIE -o field.h5: multi-pass deformation PIV of consecutive frame
// pairs (i, i+gap), streaming (memory bounded by gap + 1 frames), or of one image
// pair (shakelab piv A.png B.png), or an ensemble (summed-correlation) average.
#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <exception>
#include <mutex>
#include <thread>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cli_names.hpp"
#include "common.hpp"
#include "guard.hpp"
#include "frame_loop.hpp"
#include "piv_auto_mask.hpp"
#include "piv_picture.hpp"
#include "shakelab/piv/analysis.hpp"
#include "shakelab/piv/field_io.hpp"
#include "shakelab/piv/pair_pipeline.hpp"
#include "shakelab/piv/pair_stream.hpp"
#include "shakelab/tools/interrupt.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/vision/media.hpp"
#include "shakelab/vision/parse.hpp"
#include "shakelab/tools/plot.hpp"
#include "shakelab/tools/progress.hpp"

namespace shakelab::tools {
namespace {

struct PivCliOpts {
  InputOptions in;
  std::string image_b;
  std::string output, csv, mask, derived;
  std::string windows = "64,32,16", subpixel = "gauss3", interpolation = "bspline";
  piv::PivOptions piv;
  bool no_deform = false, ensemble = false, plot = false, no_pictures = false;
  int gap = 1;
  double px_per_mm = 0, particle_diameter_px = 0, particle_diameter_mm = 0, shake_hz = 0;
  double arrow_scale = 0;
};

// PIV option names -> command-line names, so a message names what the user typed.
[[noreturn]] void rethrow_with_cli_names(const Error& e) { throw Error(piv_message_to_cli_terms(e.what())); }

// One image file as a frame (8- or 16-bit grey; colour is converted to grey).
vision::Frame read_image(const std::string& path, int bit_depth_override, vision::Channel channel) {
  const cv::Mat m = shakelab::vision::media::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  if (m.empty()) throw Error("cannot read image '" + path + "'");
  cv::Mat g = m;
  if (m.channels() >= 3 && channel != vision::Channel::kLuma)  // --channel (B, G, R order in OpenCV)
    cv::extractChannel(m, g, channel == vision::Channel::kBlue ? 0 : channel == vision::Channel::kGreen ? 1 : 2);
  else if (m.channels() == 3) cv::cvtColor(m, g, cv::COLOR_BGR2GRAY);
  else if (m.channels() == 4) cv::cvtColor(m, g, cv::COLOR_BGRA2GRAY);
  if (g.depth() != CV_8U && g.depth() != CV_16U)
    throw Error("'" + path + "': expected 8- or 16-bit grey pixels");
  vision::Frame f;
  f.bit_depth = bit_depth_override > 0 ? bit_depth_override : (g.depth() == CV_8U ? 8 : 16);
  f.pixels = vision::Image<std::uint16_t>(g.cols, g.rows);
  for (int y = 0; y < g.rows; ++y)
    for (int x = 0; x < g.cols; ++x)
      f.pixels(x, y) = g.depth() == CV_8U ? g.at<std::uint8_t>(y, x) : g.at<std::uint16_t>(y, x);
  return f;
}

// The two images of a single pair (same size and depth).
void read_image_pair(const PivCliOpts& o, vision::Frame& fa, vision::Frame& fb) {
  if (!o.in.roi.empty() || !o.in.frames.empty())
    throw Error("--roi and --frames apply to a MOVIE, not to an image pair A B");
  const auto channel = vision::parse_channel(o.in.channel, "--channel");
  fa = read_image(o.in.path, o.in.bit_depth, channel);
  fb = read_image(o.image_b, o.in.bit_depth, channel);
  if (fa.width() != fb.width() || fa.height() != fb.height())
    throw Error("'" + o.image_b + "' is " + std::to_string(fb.width()) + "x" + std::to_string(fb.height()) + " px but '" +
                o.in.path + "' is " + std::to_string(fa.width()) + "x" + std::to_string(fa.height()) + " px");
  if (fa.bit_depth != fb.bit_depth)
    throw Error("'" + o.image_b + "' has " + std::to_string(fb.bit_depth) + "-bit pixels but '" + o.in.path + "' has " +
                std::to_string(fa.bit_depth) + "-bit");
  fb.index = 1;
}

piv::PivUnits make_units(const PivCliOpts& o, double fps) {
  piv::PivUnits c;
  if (o.px_per_mm < 0) throw Error("--px-per-mm: expected > 0");
  if (o.particle_diameter_px < 0 || o.particle_diameter_mm < 0) throw Error("--particle-diameter-px and --particle-diameter-mm: expected > 0");
  if (o.shake_hz < 0) throw Error("--shake-hz: expected a drive frequency > 0 Hz");
  double px_per_mm = o.px_per_mm;
  if (px_per_mm == 0 && o.particle_diameter_px > 0 && o.particle_diameter_mm > 0)
    px_per_mm = o.particle_diameter_px / o.particle_diameter_mm;
  c.fps = fps;
  if (px_per_mm > 0) {
    if (!(fps > 0)) throw Error("--px-per-mm/--particle-diameter-mm: velocities in m/s need the frame rate (--fps)");
    c.m_per_px = 1e-3 / px_per_mm;
  }
  c.particle_diameter_px = o.particle_diameter_px > 0
                               ? o.particle_diameter_px
                               : (o.particle_diameter_mm > 0 && px_per_mm > 0 ? o.particle_diameter_mm * px_per_mm : 0);
  c.shake_hz = o.shake_hz;
  if (o.shake_hz > 0) {
    if (!(c.particle_diameter_px > 0))
      throw Error("--shake-hz: velocities in d/tau need the particle diameter (--particle-diameter-px)");
    if (!(fps > 0)) throw Error("--shake-hz: velocities in d/tau need the frame rate (--fps)");
  }
  return c;
}

// The analysis options from the command line (validated; messages name the flags).
piv::PivOptions piv_options(const PivCliOpts& o, std::vector<piv::DerivedQuantity>& derived) {
  if (o.in.path.empty()) throw Error("no input given: MOVIE, or two images A B");
  if (o.output.empty()) throw Error("-o/--output is required (an .h5 file)");
  if (o.gap < 1) throw Error("--gap " + std::to_string(o.gap) + ": expected >= 1 frame");
  piv::PivOptions p = o.piv;
  p.windows_px = vision::parse_int_list(o.windows, "--windows");
  p.deform = !o.no_deform;
  p.subpixel = piv::parse_subpixel_method(o.subpixel, "--subpixel");
  if (o.interpolation == "bspline")
    p.interpolation = piv::Interpolation::kBSpline;
  else if (o.interpolation == "bicubic")
    p.interpolation = piv::Interpolation::kBicubic;
  else
    throw Error("--interpolation '" + o.interpolation + "': expected bspline or bicubic");
  if (!o.derived.empty())
    for (const auto& d : vision::split_list(o.derived)) {
      if (d == "vorticity")
        derived.push_back(piv::DerivedQuantity::kVorticity);
      else if (d == "divergence")
        derived.push_back(piv::DerivedQuantity::kDivergence);
      else if (d == "speed")
        derived.push_back(piv::DerivedQuantity::kSpeed);
      else
        throw Error("--derived '" + d + "': expected vorticity, divergence and/or speed");
    }
  try {
    p.validate();
  } catch (const Error& e) {
    rethrow_with_cli_names(e);
  }
  return p;
}

piv::MaskImage read_mask(const std::string& path, int w, int h) {
  piv::MaskImage mask;
  if (path.empty()) return mask;
  const cv::Mat m = shakelab::vision::media::imread(path, cv::IMREAD_GRAYSCALE);
  if (m.empty()) throw Error("--mask '" + path + "': cannot read the image");
  if (m.cols != w || m.rows != h)
    throw Error("--mask '" + path + "' is " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                " px but the frames are " + std::to_string(w) + "x" + std::to_string(h) + " px");
  mask = piv::MaskImage(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) mask(x, y) = m.at<std::uint8_t>(y, x);
  return mask;
}

// One run's state: the analyser, the output writer and what the summary reports.
struct PivRun {
  const PivCliOpts& o;
  const piv::PivAnalyzer& analyzer;
  const piv::MaskImage* mask;
  piv::PivFileWriter& writer;
  // The first image of the last pair (background of pictures): held, not copied (a
  // movie's frames are PairStream's shared buffers).
  std::shared_ptr<const piv::FloatImage> last_a;
  std::vector<std::string> warnings;
  std::size_t pairs_warned = 0;
  AutoMasker* masker = nullptr;  // --mask auto: a mask per pair
  piv::MatchSummary last_match;  // the last pair's image-matching check
  int last_passes = 0;           // passes the last pair ran (repeats of the last size included)

  const piv::MaskImage* mask_for(const piv::FloatImage& a, const piv::FloatImage& b) {
    return masker ? &masker->for_pair(a, b) : mask;
  }

  // Stores one pair's field, in px per recording frame.
  // `a`: the background of the per-pair picture (--plot); last_a is the caller's.
  void handle(const piv::FloatImage* a, piv::VectorField f, const piv::PivSummary& s, std::int64_t ia,
              std::int64_t ib, bool pictures) {
    const double frames = static_cast<double>(ib - ia);
    if (frames != 1 && frames > 0)
      for (std::size_t i = 0; i < f.size(); ++i) {
        f.u[i] = static_cast<float>(f.u[i] / frames);
        f.v[i] = static_cast<float>(f.v[i] / frames);
      }
    writer.append(f, ia, ib);
    if (!s.warnings.empty()) {
      if (warnings.empty()) warnings = s.warnings;
      ++pairs_warned;
    }
    if (pictures && o.plot && a) {
      // The names the up-front path check knows (side_outputs(): OUTPUT_pair%06d.png);
      // only the constant suffix is a printf format (an -o holding '%' stays literal).
      char buf[64];
      std::snprintf(buf, sizeof buf, "_pair%06lld.png", static_cast<long long>(ia));
      write_png(sibling(o.output, "") + buf,
                        render_field(*a, f, "pair " + std::to_string(ia) + "-" + std::to_string(ib), o.arrow_scale));
    }
    last_match = s.match;
    last_passes = s.passes_run;
  }
};

LoopResult analyze_image_pair(PivRun& run, const vision::Frame& fa, const vision::Frame& fb) {
  piv::FloatImage a, b;
  piv::to_float(fa.pixels.view(), fa.bit_depth, a);
  piv::to_float(fb.pixels.view(), fb.bit_depth, b);
  piv::PivSummary s;
  const auto f = run.analyzer.analyze(a, b, run.mask_for(a, b), &s);
  run.last_a = std::make_shared<const piv::FloatImage>(std::move(a));
  run.handle(run.last_a.get(), f, s, 0, 1, false);
  return {1, true};
}

// One thread per core asked for: with --threads 1 the frames are decoded, analysed
// and written on this thread, one after the other (a one-core run); with more, a
// movie's frames are decoded and converted on this thread, which hands them over
// shared (no copies) to N workers analysing N pairs at once, one each
// (piv::PairPipeline), and the fields are written in order on the pipeline's writer
// thread (decoding of frame k + 2, analysis of pairs k and k + 1 and writing of pair
// k - 1 overlap); a movie of one pair splits its windows between the threads
// and writes on AsyncHandler's thread. Same output every way: a field does not
// depend on the thread count and the writer takes the pairs in order.
int pipeline_threads(const PivCliOpts& o) {
  return o.piv.threads > 0 ? o.piv.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Writes pairs on its own thread, one pair in hand and one waiting at most (the
// analysis runs at most one pair ahead of the file). An error there (HDF5, a
// picture) is rethrown on the analysing thread at the next submit() or at finish().
class AsyncHandler {
 public:
  explicit AsyncHandler(PivRun& run) : run_(run), thread_([this] { loop(); }) {}
  ~AsyncHandler() {
    {
      std::lock_guard<std::mutex> lock(m_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  // Queues one pair (waits while one is already waiting).
  void submit(const piv::FloatImage* picture_a, piv::VectorField f, const piv::PivSummary& s, std::int64_t ia,
              std::int64_t ib) {
    std::unique_lock<std::mutex> lock(m_);
    cv_.wait(lock, [&] { return !waiting_ || error_; });
    if (error_) std::rethrow_exception(error_);
    job_.has_picture = picture_a != nullptr;
    if (picture_a) job_.a = *picture_a;  // reuses the job's buffer
    job_.f = std::move(f);
    job_.s = s;
    job_.ia = ia;
    job_.ib = ib;
    waiting_ = true;
    cv_.notify_all();
  }
  // Waits until every submitted pair is written; rethrows the writer's error.
  void finish() {
    std::unique_lock<std::mutex> lock(m_);
    cv_.wait(lock, [&] { return (!waiting_ && !busy_) || error_; });
    if (error_) std::rethrow_exception(error_);
  }

 private:
  struct Job {
    piv::FloatImage a;
    bool has_picture = false;
    piv::VectorField f;
    piv::PivSummary s;
    std::int64_t ia = 0, ib = 0;
  };
  void loop() {
    Job mine;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(m_);
        cv_.wait(lock, [&] { return waiting_ || stop_; });
        if (!waiting_) return;  // stop_ and nothing left
        std::swap(mine, job_);
        waiting_ = false;
        busy_ = true;
      }
      cv_.notify_all();
      std::exception_ptr err;
      try {
        run_.handle(mine.has_picture ? &mine.a : nullptr, std::move(mine.f), mine.s, mine.ia, mine.ib, true);
      } catch (...) {
        err = std::current_exception();
      }
      {
        std::lock_guard<std::mutex> lock(m_);
        busy_ = false;
        if (err && !error_) error_ = err;
      }
      cv_.notify_all();
      if (err) return;
    }
  }
  PivRun& run_;
  std::mutex m_;
  std::condition_variable cv_;
  Job job_;
  bool waiting_ = false, busy_ = false, stop_ = false;
  std::exception_ptr error_;
  std::thread thread_;  // last: started once the members above exist
};

LoopResult analyze_pairs(PivRun& run, piv::PairStream& pairs) {
  piv::PivWorkspace ws;
  const bool pictures = run.o.plot;
  const int threads = pipeline_threads(run.o);
  if (threads <= 1) {
    return run_loop({"piv", pairs.expected_pairs(), "pairs", run.o.in.quiet}, [&] {
      if (!pairs.next()) return false;
      piv::PivSummary s;
      auto f = run.analyzer.analyze(pairs.a(), pairs.b(), run.mask_for(pairs.a(), pairs.b()), &s, &ws);
      run.last_a = pairs.a_shared();
      run.handle(&pairs.a(), std::move(f), s, pairs.frame_a(), pairs.frame_b(), true);
      return true;
    });
  }
  if (pairs.expected_pairs() >= 2) {
    // Two pairs or more on several threads: whole pairs in parallel, one thread each
    // (piv::PairPipeline: 2 threads split one pair's windows at only 1.5-1.7x, two
    // pairs share nothing), written in order on the pipeline's own thread. Same
    // fields as one thread. A lone pair keeps the split of its windows below.
    // Pairs beyond a multiple of the thread count (the count the source gives) go
    // first, one at a time with the windows split, while the pipeline is still empty:
    // so the pipeline's last round keeps every thread busy (an odd count on 2 threads
    // would otherwise end with one pair on one thread and the other idle).
    const std::int64_t head = pairs.expected_pairs() % threads;
    std::int64_t started = 0;
    piv::PairPipeline pipe(run.analyzer, threads, [&run](piv::PairPipeline::Result& res) {
      run.handle(res.a, std::move(res.field), res.summary, res.frame_a, res.frame_b, true);
    });
    const LoopResult r = run_loop({"piv", pairs.expected_pairs(), "pairs", run.o.in.quiet}, [&] {
      if (!pairs.next()) return false;
      if (started++ < head) {
        piv::PivSummary s;
        auto f = run.analyzer.analyze(pairs.a(), pairs.b(), run.mask_for(pairs.a(), pairs.b()), &s, &ws);
        run.last_a = pairs.a_shared();
        run.handle(&pairs.a(), std::move(f), s, pairs.frame_a(), pairs.frame_b(), true);
        return true;
      }
      // The frames are handed over shared (no copies; PairStream converts the next
      // frame into a buffer nobody holds).
      pipe.submit(pairs.a_shared(), pairs.b_shared(), run.mask_for(pairs.a(), pairs.b()), pairs.frame_a(),
                  pairs.frame_b());
      run.last_a = pairs.a_shared();  // the background of the final picture
      return true;
    });
    // Also after an interrupt: the pairs in flight (at most pipe.capacity()) are
    // finished and written, so the partial file holds every pair counted.
    pipe.finish();
    return r;
  }
  AsyncHandler writer(run);
  const LoopResult r = run_loop({"piv", pairs.expected_pairs(), "pairs", run.o.in.quiet}, [&] {
    if (!pairs.next()) return false;
    piv::PivSummary s;
    auto f = run.analyzer.analyze(pairs.a(), pairs.b(), run.mask_for(pairs.a(), pairs.b()), &s, &ws);
    run.last_a = pairs.a_shared();  // the background of the final picture
    writer.submit(pictures ? &pairs.a() : nullptr, std::move(f), s, pairs.frame_a(), pairs.frame_b());
    return true;
  });
  writer.finish();
  return r;
}

// --mask auto with --ensemble: the union of the auto masks of all pairs (one extra
// replay of the pairs, from memory when they fit).
piv::MaskImage ensemble_mask(AutoMasker& masker, piv::PairStream& pairs, int w, int h) {
  piv::MaskImage all(w, h);
  std::fill(all.data(), all.data() + all.size(), std::uint8_t{0});
  std::int64_t n = 0;
  while (pairs.next()) {
    throw_if_interrupted();
    const auto& m = masker.for_pair(pairs.a(), pairs.b());
    for (std::size_t i = 0; i < all.size(); ++i) all.data()[i] |= m.data()[i];
    ++n;
  }
  pairs.rewind();
  std::size_t masked = 0;
  for (std::size_t i = 0; i < all.size(); ++i) masked += all.data()[i] != 0;
  std::fprintf(stderr, "piv: --mask auto, ensemble: union of %lld pairs' masks (%.1f %% of pixels; %s)\n",
               static_cast<long long>(n), 100.0 * masked / std::max<std::size_t>(1, all.size()),
               masker.describe().c_str());
  return all;
}

// Ensemble: every pass reads all pairs (replayed from memory when they fit).
LoopResult analyze_ensemble(PivRun& run, piv::PairStream& pairs) {
  const auto passes = static_cast<std::int64_t>(run.analyzer.options().windows_px.size());
  Progress bar("piv", passes, "passes", run.o.in.quiet);
  std::int64_t pass = 0, first_a = -1, pair_frames = 1, last_b = -1, used = 0;
  const auto source = pairs.pair_source();
  const auto counted = [&](std::int64_t k, piv::FloatImage& a, piv::FloatImage& b) {
    if (k == 0) bar.update(pass++);
    throw_if_interrupted();
    if (!source(k, a, b)) return false;
    if (k == 0) first_a = pairs.frame_a(), pair_frames = pairs.frame_b() - pairs.frame_a();
    last_b = pairs.frame_b();
    return true;
  };
  piv::PivSummary s;
  piv::VectorField f;
  try {
    f = run.analyzer.analyze_ensemble(counted, pairs.width(), pairs.height(), run.mask, &s, &used);
  } catch (const Interrupted&) {
    bar.finish();
    return {0, false};
  }
  bar.finish();
  pairs.rewind();
  if (!pairs.next()) throw Error("'" + run.o.in.path + "': no frames");
  // Stored as the first pair's frames; the attributes give the whole span.
  run.last_a = pairs.a_shared();
  run.handle(&pairs.a(), f, s, first_a, first_a + pair_frames, false);
  run.writer.set_attributes({{"ensemble_pairs", std::int64_t{used}}, {"ensemble_first_frame", first_a},
                             {"ensemble_last_frame", last_b}});
  return {1, true};
}

void report(const PivRun& run, const std::string& csv, const std::string& png) {
  const piv::VectorField& last = run.writer.mean().last();
  std::fprintf(stderr, "piv: %zu pairs, %dx%d vectors (%d px windows, step %d px) -> %s", run.writer.pairs(), last.nx,
               last.ny, last.window_px, last.step_px, run.o.output.c_str());
  if (!csv.empty()) std::fprintf(stderr, ", %s", csv.c_str());
  if (!png.empty()) std::fprintf(stderr, ", %s", png.c_str());
  const std::size_t nvalid = last.count(piv::Flag::kValid), nrep = last.count(piv::Flag::kReplaced),
                    ninv = last.count(piv::Flag::kInvalid), nmask = last.count(piv::Flag::kMasked);
  const double nall = std::max<double>(1.0, static_cast<double>(last.size()));
  std::fprintf(stderr,
               "\npiv: last pair: %zu valid (%.1f %%), %zu replaced (%.1f %%), %zu invalid (%.1f %%), %zu masked (%.1f %%)\n",
               nvalid, 100 * nvalid / nall, nrep, 100 * nrep / nall, ninv, 100 * ninv / nall, nmask, 100 * nmask / nall);
  if (run.last_passes > 0) {
    const int sizes = static_cast<int>(run.analyzer.options().windows_px.size());
    std::fprintf(stderr, "piv: last pair: %d passes (%d window sizes, the last repeated %d times)\n", run.last_passes,
                 sizes, std::max(0, run.last_passes - sizes));
  }
  if (run.last_match.checked > 0)
    std::fprintf(stderr, "piv: last pair: image-matching check rejected %zu valid and %zu replaced of %zu vectors\n",
                 run.last_match.rejected_valid, run.last_match.rejected_replaced, run.last_match.checked);
  if (run.masker) std::fprintf(stderr, "piv: %s\n", run.masker->describe().c_str());
  if (!run.warnings.empty())
    std::fprintf(stderr, "piv: warning (%zu of %zu pairs): %s\n", run.pairs_warned, run.writer.pairs(),
                 run.warnings.front().c_str());
}

void run_piv(PivCliOpts& o) {
  std::vector<piv::DerivedQuantity> derived;
  piv::PivOptions p = piv_options(o, derived);
  // Inputs: two images, or pairs of a movie streamed frame by frame.
  const bool two_images = !o.image_b.empty();
  vision::Frame fa, fb;
  std::unique_ptr<piv::PairStream> pairs;
  if (two_images)
    read_image_pair(o, fa, fb);
  else
    pairs = std::make_unique<piv::PairStream>(
        [&o] {
          // Decoded on this thread, except for an ensemble on several threads (its
          // analysis runs here, so the next frames are decoded ahead on a prefetch
          // thread). With --threads 1 that makes a one-core run; with N >= 2 on a
          // movie this thread only decodes, converts and hands the pairs to the
          // pipeline's workers (it waits most of the time: 2 frames of ~14 ms PNG
          // decoding per ~95 ms pair analysis on 2 threads), so a prefetch thread
          // would add nothing but its own frame buffers, each faulted in page by page
          // in that thread's malloc arena (~6 000 page faults, ~0.1 CPU s, on the
          // 20-pair 1024^2 benchmark movie; docs/benchmarks.md, "Movie: session 9").
          return pipeline_threads(o) >= 2 && o.ensemble ? vision::prefetch(open_input(o.in)) : open_input(o.in);
        },
        o.gap, o.ensemble ? piv::PairStream::kDefaultCacheBytes : 0);
  const int w = two_images ? fa.width() : pairs->width(), h = two_images ? fa.height() : pairs->height();
  try {
    p.validate_for(w, h);
  } catch (const Error& e) {
    rethrow_with_cli_names(e);
  }
  std::string mask_file;  // --mask FILE, or the FILE of --mask auto,FILE
  const bool auto_mask = is_auto_mask(o.mask, mask_file);
  if (!auto_mask) mask_file = o.mask;
  piv::MaskImage mask = read_mask(mask_file, w, h);
  std::unique_ptr<AutoMasker> masker;
  if (auto_mask) {
    // Half a final window above the base and inside the walls: a window is masked when
    // more than half of it is, so every window that contains plate or wall is.
    vision::AutoMaskOptions amo;
    amo.margin_px = p.windows_px.back() / 2;
    masker = std::make_unique<AutoMasker>(two_images ? nullptr : &o.in, w, h, mask, amo);
    // Ensemble: one mask for the summed correlation, the union of every pair's (a
    // window the plate covers in any pair would add the plate's correlation to the sum).
    if (o.ensemble) {
      mask = ensemble_mask(*masker, *pairs, w, h);
      masker.reset();
    }
  }
  const piv::PivUnits units = make_units(o, two_images ? o.in.fps : pairs->source().fps());
  const piv::PivAnalyzer analyzer(p);
  vision::OutputFile out(o.output);
  vision::H5Writer h5(out.temp_path().string());
  h5.write_provenance(two_images ? vision::Provenance{command_line(), o.in.path + " " + o.image_b, units.fps}
                                 : provenance_for(pairs->source()));
  piv::PivFileWriter writer(h5, units, derived);
  PivRun run{o, analyzer, mask.empty() ? nullptr : &mask, writer, {}, {}, 0, masker.get(), {}};
  const LoopResult r = two_images ? analyze_image_pair(run, fa, fb)
                       : o.ensemble ? analyze_ensemble(run, *pairs)
                                    : analyze_pairs(run, *pairs);
  if (writer.pairs() == 0) {
    if (!r.complete) throw Interrupted();
    throw Error("'" + o.in.path + "': the frame range gives no pair (needs at least " + std::to_string(o.gap + 1) + " frames)");
  }
  writer.finish();
  auto attrs = piv::piv_attributes(p, {o.mask.empty() ? std::string("none") : o.mask, o.gap, o.ensemble}, units);
  attrs.push_back({"pairs", static_cast<std::int64_t>(writer.pairs())});
  attrs.push_back({"complete", std::int64_t{r.complete ? 1 : 0}});
  writer.set_attributes(attrs);
  h5.close();
  commit_or_keep(out, {static_cast<std::int64_t>(writer.pairs()), r.complete}, "piv", "pairs");
  const bool single = writer.pairs() == 1;
  const piv::VectorField shown = single ? writer.mean().last() : writer.mean().mean();
  std::string csv = o.csv;
  if (csv.empty() && single && !o.no_pictures) csv = side_output_path("piv", "single-csv", o.output);
  if (!csv.empty()) piv::write_csv(csv, shown, "shakelab piv: " + command_line());
  std::string png;
  if (!o.no_pictures) {
    png = side_output_path("piv", single ? "single-picture" : "mean-picture", o.output);
    const std::string title = single ? (o.ensemble ? "ensemble field" : "PIV field")
                                     : "mean of " + std::to_string(writer.pairs()) + " pairs";
    write_png(png, render_field(*run.last_a, shown, title, o.arrow_scale));
  }
  report(run, csv, png);
}

}  // namespace

void add_piv_command(CLI::App& app) {
  auto o = std::make_shared<PivCliOpts>();
  auto* cmd = app.add_subcommand(
      "piv",
      "Multi-pass deformation PIV (FFT cross-correlation, windows refined e.g. 64 -> 32 -> 16 px):\n"
      "  shakelab piv MOVIE -o field.h5      pairs (i, i+gap) of the frame range, streamed\n"
      "  shakelab piv A.png B.png -o f.h5    one image pair (also writes f.csv)\n"
      "  shakelab piv MOVIE --ensemble ...   one time-averaged field from summed correlations\n"
      "Displacements in px/frame, image axes (x right, y down).");
  add_input_options(cmd, o->in, /*positional_optional=*/true);
  cmd->add_option("IMAGE_B", o->image_b, "Second image of a single pair (MOVIE is then the first)");
  cmd->add_option("-o,--output", o->output, "Output HDF5 file (see docs/formats.md, PIV)");
  cmd->add_option("--windows", o->windows, "Window sizes per pass in px, non-increasing")->capture_default_str();
  cmd->add_option("--overlap", o->piv.overlap, "Window overlap, fraction in [0, 1)")->capture_default_str();
  cmd->add_flag("--no-deform", o->no_deform, "Offset windows by the predictor instead of deforming the images");
  cmd->add_option("--interpolation", o->interpolation, "Deformation interpolation: bspline or bicubic")->capture_default_str();
  cmd->add_option("--iterations", o->piv.final_iterations, "Extra repeats (max) of the last pass")->capture_default_str();
  cmd->add_option("--tolerance", o->piv.iteration_tolerance_px, "RMS change (px) that ends the repeats")->capture_default_str();
  cmd->add_option("--residual-tolerance", o->piv.residual_tolerance_px,
                  "No repeats when the first last-size pass corrects the predictor by less (RMS px; gauss fits; 0 = off)")
      ->capture_default_str();
  cmd->add_option("--subpixel", o->subpixel, "Peak fit: gauss3, gauss2d, parabolic, centroid")->capture_default_str();
  cmd->add_option("--median-threshold", o->piv.validation.median_threshold,
                  "Normalised median test threshold (Westerweel & Scarano 2005)")->capture_default_str();
  cmd->add_option("--median-eps", o->piv.validation.median_eps_px, "Median test noise level eps, px")->capture_default_str();
  cmd->add_option("--min-peak-ratio", o->piv.validation.min_peak_ratio, "Reject below this first/second peak ratio (0 = off)")
      ->capture_default_str();
  cmd->add_option("--min-correlation", o->piv.validation.min_correlation, "Reject below this normalised peak (0 = off)")
      ->capture_default_str();
  cmd->add_option("--max-displacement-px", o->piv.validation.max_displacement_px, "Reject |u| or |v| above this (0 = off)")
      ->capture_default_str();
  cmd->add_option("--mask", o->mask,
                  "Static mask image, same size as the frames: nonzero pixels are excluded; 'auto' masks the base\n"
                  "plate and below, the side walls and static structures; 'auto,FILE' adds FILE (docs/piv.md)");
  cmd->add_option("--match-margin", o->piv.validation.match_margin,
                  "Image-matching check: reject a vector that a candidate beats by this much ZNCC (0 = off)")
      ->capture_default_str();
  cmd->add_option("--min-texture", o->piv.min_texture,
                  "Mask windows whose s.d. (fraction of full scale) is below this (0 = off)")->capture_default_str();
  cmd->add_option("--threads", o->piv.threads, "Threads (0 = all cores; 1 = decoding, analysis and writing on one thread)")->capture_default_str();
  cmd->add_option("--gap", o->gap, "Pair frames i and i+gap of the selected range")->capture_default_str();
  cmd->add_flag("--ensemble", o->ensemble, "Ensemble PIV: sum the correlation planes of all pairs (one field)");
  cmd->add_option("--px-per-mm", o->px_per_mm, "Scale, px per mm (gives m/s with --fps)");
  cmd->add_option("--particle-diameter-px", o->particle_diameter_px, "Particle diameter d in px (gives d/tau with --shake-hz)");
  cmd->add_option("--particle-diameter-mm", o->particle_diameter_mm, "Particle diameter in mm (with -px: the scale)");
  cmd->add_option("--shake-hz", o->shake_hz, "Drive frequency f in Hz: velocities also in d/tau (tau = 1/f)");
  cmd->add_option("--derived", o->derived, "Also write vorticity, divergence and/or speed (comma list)");
  cmd->add_option("--csv", o->csv, "CSV x,y,u,v,flag (default for a single pair: OUTPUT.csv; movies: the mean)");
  cmd->add_flag("--plot", o->plot, "Also a PNG per pair (OUTPUT_pairNNNNNN.png)");
  cmd->add_option("--arrow-scale", o->arrow_scale, "Arrow length per px/frame in pictures (0 = auto)")->capture_default_str();
  cmd->add_flag("--no-pictures", o->no_pictures, "Write only the HDF5 file (and files named explicitly)");
  cmd->callback([o] { run_piv(*o); });
}

}  // namespace shakelab::tools
