// shakelab piv MOVIE -o field.h5: multi-pass deformation PIV of consecutive frame
// pairs (i, i+gap), streaming (memory bounded by gap + 1 frames), or of one image
// pair (shakelab piv A.png B.png), or an ensemble (summed-correlation) average.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common.hpp"
#include "piv_auto_mask.hpp"
#include "piv_picture.hpp"
#include "shakelab/piv/analysis.hpp"
#include "shakelab/piv/field_io.hpp"
#include "shakelab/vision/interrupt.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/vision/parse.hpp"
#include "shakelab/vision/plot.hpp"
#include "shakelab/vision/progress.hpp"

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

// Library option names -> command-line names, so a message names what the user typed.
[[noreturn]] void rethrow_with_cli_names(const Error& e) {
  std::string m = e.what();
  const std::pair<const char*, const char*> names[] = {
      {"windows_px", "--windows"}, {"overlap", "--overlap"}, {"final_iterations", "--iterations"},
      {"iteration_tolerance_px", "--tolerance"}, {"min_texture", "--min-texture"}, {"threads", "--threads"},
      {"validation option median_eps_px", "--median-eps"}, {"validation option median_threshold", "--median-threshold"},
      {"validation option min_peak_ratio", "--min-peak-ratio"}, {"validation option min_correlation", "--min-correlation"},
      {"validation option max_displacement_px", "--max-displacement-px"}};
  for (const auto& [lib, cli] : names)
    if (m.rfind(lib, 0) == 0) throw Error(std::string(cli) + m.substr(std::string(lib).size()));
  throw Error(m);
}

// One image file as a frame (8- or 16-bit grey; colour is converted to grey).
vision::Frame read_image(const std::string& path, int bit_depth_override, vision::Channel channel) {
  const cv::Mat m = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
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

struct Calibration {
  double m_per_px = 0;  // 0: not calibrated
  double fps = 0;
  double d_px = 0, shake_hz = 0;  // d/tau scale when both > 0
  bool metric() const { return m_per_px > 0 && fps > 0; }
  bool dtau() const { return d_px > 0 && shake_hz > 0 && fps > 0; }
};

Calibration make_calibration(const PivCliOpts& o, double fps) {
  Calibration c;
  if (o.px_per_mm < 0) throw Error("--px-per-mm: expected > 0");
  if (o.particle_diameter_px < 0 || o.particle_diameter_mm < 0) throw Error("--particle-diameter-px/-mm: expected > 0");
  if (o.shake_hz < 0) throw Error("--shake-hz: expected a drive frequency > 0 Hz");
  double px_per_mm = o.px_per_mm;
  if (px_per_mm == 0 && o.particle_diameter_px > 0 && o.particle_diameter_mm > 0)
    px_per_mm = o.particle_diameter_px / o.particle_diameter_mm;
  c.fps = fps;
  if (px_per_mm > 0) {
    if (!(fps > 0)) throw Error("--px-per-mm/--particle-diameter-mm: velocities in m/s need the frame rate (--fps)");
    c.m_per_px = 1e-3 / px_per_mm;
  }
  c.d_px = o.particle_diameter_px > 0 ? o.particle_diameter_px
                                      : (o.particle_diameter_mm > 0 && px_per_mm > 0 ? o.particle_diameter_mm * px_per_mm : 0);
  c.shake_hz = o.shake_hz;
  if (o.shake_hz > 0) {
    if (!(c.d_px > 0)) throw Error("--shake-hz: velocities in d/tau need the particle diameter (--particle-diameter-px)");
    if (!(fps > 0)) throw Error("--shake-hz: velocities in d/tau need the frame rate (--fps)");
  }
  return c;
}

// Streams pairs and writes the HDF5 file.
class FieldWriter {
 public:
  FieldWriter(vision::H5Writer& h5, const piv::VectorField& first, const Calibration& cal,
              const std::vector<std::string>& derived)
      : h5_(h5), cal_(cal), derived_(derived), n_(first.size()) {
    piv::write_grid(h5, first);
    const std::vector<hsize_t> rec{static_cast<hsize_t>(first.ny), static_cast<hsize_t>(first.nx)};
    const std::string axes = "pair, y (row index, downward), x (column index, rightward)";
    const auto at = [&](const std::string& units, const std::string& def) {
      return vision::Attrs{{"units", units}, {"axes", axes}, {"definition", def}};
    };
    u_ = std::make_unique<vision::H5Appender<float>>(h5, "/piv/u", rec, at("px/frame", "displacement along x (right) per recording frame: pair displacement / (frame_b - frame_a)"));
    v_ = std::make_unique<vision::H5Appender<float>>(h5, "/piv/v", rec, at("px/frame", "displacement along y (down) per recording frame"));
    flag_ = std::make_unique<vision::H5Appender<std::uint8_t>>(h5, "/piv/flag", rec,
                                                               at("1", "0 valid, 1 replaced, 2 invalid, 3 masked"));
    pr_ = std::make_unique<vision::H5Appender<float>>(h5, "/piv/peak_ratio", rec, at("1", "first / second correlation peak"));
    if (cal.metric()) {
      um_ = std::make_unique<vision::H5Appender<float>>(h5, "/piv/u_m_per_s", rec, at("m/s", "u x m_per_px x fps"));
      vm_ = std::make_unique<vision::H5Appender<float>>(h5, "/piv/v_m_per_s", rec, at("m/s", "v x m_per_px x fps (down)"));
    }
    if (cal.dtau()) {
      ud_ = std::make_unique<vision::H5Appender<float>>(h5, "/piv/u_d_per_tau", rec,
                                                        at("d/tau", "u fps / (d_px shake_hz): diameters per drive period"));
      vd_ = std::make_unique<vision::H5Appender<float>>(h5, "/piv/v_d_per_tau", rec, at("d/tau", "as u_d_per_tau, down"));
    }
    for (const auto& d : derived) {
      if (d == "vorticity")
        der_.push_back(std::make_unique<vision::H5Appender<float>>(
            h5, "/piv/vorticity", rec, at("1/frame", "dv/dx - du/dy (image axes; > 0 clockwise on screen)")));
      else if (d == "divergence")
        der_.push_back(std::make_unique<vision::H5Appender<float>>(h5, "/piv/divergence", rec, at("1/frame", "du/dx + dv/dy")));
      else if (d == "speed")
        der_.push_back(std::make_unique<vision::H5Appender<float>>(h5, "/piv/speed", rec, at("px/frame", "sqrt(u^2 + v^2)")));
    }
    sum_u_.assign(n_, 0.0);
    sum_v_.assign(n_, 0.0);
    count_.assign(n_, 0);
  }

  void append(const piv::VectorField& f, std::int64_t frame_a, std::int64_t frame_b) {
    u_->append(f.u.data());
    v_->append(f.v.data());
    std::vector<std::uint8_t> fl(n_);
    for (std::size_t i = 0; i < n_; ++i) fl[i] = static_cast<std::uint8_t>(f.flag[i]);
    flag_->append(fl.data());
    pr_->append(f.peak_ratio.data());
    std::vector<float> tmp(n_);
    const auto scaled = [&](const std::vector<float>& c, double k) {
      for (std::size_t i = 0; i < n_; ++i) tmp[i] = static_cast<float>(c[i] * k);
      return tmp.data();
    };
    if (um_) {
      const double k = cal_.m_per_px * cal_.fps;
      um_->append(scaled(f.u, k));
      vm_->append(scaled(f.v, k));
    }
    if (ud_) {
      const double k = cal_.fps / (cal_.d_px * cal_.shake_hz);
      ud_->append(scaled(f.u, k));
      vd_->append(scaled(f.v, k));
    }
    for (std::size_t d = 0; d < der_.size(); ++d) {
      const auto& name = derived_[d];
      const auto q = name == "vorticity" ? piv::vorticity(f) : name == "divergence" ? piv::divergence(f) : piv::speed(f);
      der_[d]->append(q.data());
    }
    for (std::size_t i = 0; i < n_; ++i)
      if (f.flag[i] == piv::Flag::kValid || f.flag[i] == piv::Flag::kReplaced) {
        sum_u_[i] += f.u[i];
        sum_v_[i] += f.v[i];
        ++count_[i];
      }
    frame_a_.push_back(frame_a);
    frame_b_.push_back(frame_b);
  }

  // The mean field over pairs (valid and replaced vectors), flagged invalid where
  // no pair had one, masked where the last pair was masked.
  piv::VectorField mean(const piv::VectorField& like) const {
    piv::VectorField m = like;
    for (std::size_t i = 0; i < n_; ++i) {
      if (like.flag[i] == piv::Flag::kMasked) continue;
      m.flag[i] = count_[i] ? piv::Flag::kValid : piv::Flag::kInvalid;
      m.u[i] = count_[i] ? static_cast<float>(sum_u_[i] / count_[i]) : 0.0f;
      m.v[i] = count_[i] ? static_cast<float>(sum_v_[i] / count_[i]) : 0.0f;
    }
    return m;
  }

  void finish(const piv::VectorField& like) {
    const std::vector<hsize_t> dims{static_cast<hsize_t>(like.ny), static_cast<hsize_t>(like.nx)};
    const auto m = mean(like);
    const vision::Attrs ax{{"axes", std::string("y (row index, downward), x (column index, rightward)")}};
    auto a = ax;
    a.push_back({"units", std::string("px/frame")});
    a.push_back({"definition", std::string("mean over pairs of valid and replaced vectors")});
    h5_.write("/piv/mean_u", m.u.data(), dims, a);
    h5_.write("/piv/mean_v", m.v.data(), dims, a);
    std::vector<std::int32_t> c(count_.begin(), count_.end());
    auto ac = ax;
    ac.push_back({"units", std::string("pairs")});
    h5_.write("/piv/mean_count", c.data(), dims, ac);
    h5_.write("/piv/frame_a", frame_a_, {{"units", std::string("frame number in source")}});
    h5_.write("/piv/frame_b", frame_b_, {{"units", std::string("frame number in source")}});
    if (cal_.fps > 0) {
      std::vector<double> t;
      for (std::size_t k = 0; k < frame_a_.size(); ++k) t.push_back(0.5 * (frame_a_[k] + frame_b_[k]) / cal_.fps);
      h5_.write("/piv/time_s", t, {{"units", std::string("s")}, {"definition", std::string("mid-time of the pair")}});
    }
  }
  std::size_t pairs() const { return frame_a_.size(); }

 private:
  vision::H5Writer& h5_;
  Calibration cal_;
  std::vector<std::string> derived_;
  std::size_t n_;
  std::unique_ptr<vision::H5Appender<float>> u_, v_, pr_, um_, vm_, ud_, vd_;
  std::unique_ptr<vision::H5Appender<std::uint8_t>> flag_;
  std::vector<std::unique_ptr<vision::H5Appender<float>>> der_;
  std::vector<double> sum_u_, sum_v_;
  std::vector<std::int64_t> count_;
  std::vector<std::int64_t> frame_a_, frame_b_;
};

vision::Attrs option_attrs(const PivCliOpts& o, const piv::PivOptions& p, const Calibration& cal, bool ensemble) {
  std::vector<double> win(p.windows_px.begin(), p.windows_px.end());
  vision::Attrs a{{"windows_px", win},
                  {"window_px", std::int64_t{p.windows_px.back()}},
                  {"step_px", std::int64_t{p.step_px(static_cast<int>(p.windows_px.size()) - 1)}},
                  {"overlap", p.overlap},
                  {"deform", std::int64_t{p.deform ? 1 : 0}},
                  {"interpolation", std::string(piv::to_string(p.interpolation))},
                  {"final_iterations", std::int64_t{p.final_iterations}},
                  {"iteration_tolerance_px", p.iteration_tolerance_px},
                  {"subpixel", std::string(piv::to_string(p.subpixel))},
                  {"median_test", std::int64_t{p.validation.median_test ? 1 : 0}},
                  {"median_eps_px", p.validation.median_eps_px},
                  {"median_threshold", p.validation.median_threshold},
                  {"min_peak_ratio", p.validation.min_peak_ratio},
                  {"min_correlation", p.validation.min_correlation},
                  {"max_displacement_px", p.validation.max_displacement_px},
                  {"median_iterative", std::int64_t{p.validation.median_iterative ? 1 : 0}},
                  {"cluster_radius", std::int64_t{p.validation.cluster_radius}},
                  {"cluster_threshold", p.validation.cluster_threshold},
                  {"match_margin", p.validation.match_margin},
                  {"min_texture", p.min_texture},
                  {"mask", o.mask.empty() ? std::string("none") : o.mask},
                  {"pair_gap", std::int64_t{o.gap}},
                  {"mode", std::string(ensemble ? "ensemble (summed correlation)" : "pairs")},
                  {"axes", std::string("x right, y down (image axes); u, v in px/frame, positive right / down")},
                  {"fps", cal.fps}};
  if (cal.metric()) a.push_back({"m_per_px", cal.m_per_px});
  if (cal.dtau()) {
    a.push_back({"particle_diameter_px", cal.d_px});
    a.push_back({"shake_hz", cal.shake_hz});
  }
  return a;
}

void run_piv(PivCliOpts& o) {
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
  std::vector<std::string> derived;
  if (!o.derived.empty())
    for (const auto& d : vision::split_list(o.derived)) {
      if (d != "vorticity" && d != "divergence" && d != "speed")
        throw Error("--derived '" + d + "': expected vorticity, divergence and/or speed");
      derived.push_back(d);
    }
  try {
    p.validate();
  } catch (const Error& e) {
    rethrow_with_cli_names(e);
  }

  // Inputs: two images, or a movie streamed frame by frame.
  const bool two_images = !o.image_b.empty();
  std::unique_ptr<vision::FrameSource> src;
  vision::Frame fa, fb;
  int w, h;
  double fps = o.in.fps;
  if (two_images) {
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
    w = fa.width();
    h = fa.height();
  } else {
    src = vision::prefetch(open_input(o.in));
    w = src->width();
    h = src->height();
    fps = src->fps();
  }
  try {
    p.validate_for(w, h);
  } catch (const Error& e) {
    rethrow_with_cli_names(e);
  }
  piv::MaskImage mask;
  std::string mask_file;  // --mask FILE, or the FILE of --mask auto,FILE (issue 13)
  const bool auto_mask = is_auto_mask(o.mask, mask_file);
  if (!auto_mask) mask_file = o.mask;
  if (auto_mask && o.ensemble) throw Error("--mask auto: not available with --ensemble (the base moves between pairs)");
  if (!mask_file.empty()) {
    const cv::Mat m = cv::imread(mask_file, cv::IMREAD_GRAYSCALE);
    if (m.empty()) throw Error("--mask '" + mask_file + "': cannot read the image");
    if (m.cols != w || m.rows != h)
      throw Error("--mask '" + mask_file + "' is " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                  " px but the frames are " + std::to_string(w) + "x" + std::to_string(h) + " px");
    mask = piv::MaskImage(w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) mask(x, y) = m.at<std::uint8_t>(y, x);
  }
  std::unique_ptr<AutoMasker> masker;
  if (auto_mask) {
    // Half a final window above the base and inside the walls: a window is masked when
    // more than half of it is, so every window that contains plate or wall is.
    vision::AutoMaskOptions amo;
    amo.margin_px = p.windows_px.back() / 2;
    masker = std::make_unique<AutoMasker>(two_images ? nullptr : &o.in, w, h, mask, amo);
  }
  const auto mask_for = [&](const piv::FloatImage& ma, const piv::FloatImage& mb) -> const piv::MaskImage* {
    if (masker) return &masker->for_pair(ma, mb);
    return mask.empty() ? nullptr : &mask;
  };
  const Calibration cal = make_calibration(o, fps);
  const piv::PivAnalyzer analyzer(p);

  vision::OutputFile out(o.output);
  vision::H5Writer h5(out.temp_path().string());
  h5.write_provenance(two_images ? vision::Provenance{command_line(), o.in.path + " " + o.image_b, fps}
                                 : provenance_for(*src));
  std::unique_ptr<FieldWriter> writer;
  piv::VectorField last;
  piv::FloatImage last_a;
  piv::MatchSummary last_match;
  std::vector<std::string> warnings;
  std::size_t pairs_warned = 0;
  bool interrupted = false;
  const std::string png_base = sibling(o.output, "");
  const auto handle = [&](const piv::FloatImage& a, piv::VectorField f, const piv::PivSummary& s,
                          std::int64_t ia, std::int64_t ib) {
    // Displacements over the pair -> px per recording frame.
    const double frames = static_cast<double>(ib - ia);
    if (frames != 1 && frames > 0)
      for (std::size_t i = 0; i < f.size(); ++i) {
        f.u[i] = static_cast<float>(f.u[i] / frames);
        f.v[i] = static_cast<float>(f.v[i] / frames);
      }
    if (!writer) writer = std::make_unique<FieldWriter>(h5, f, cal, derived);
    writer->append(f, ia, ib);
    if (!s.warnings.empty()) {
      if (warnings.empty()) warnings = s.warnings;
      ++pairs_warned;
    }
    if (o.plot && !two_images && !o.ensemble) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "_pair%06lld.png", static_cast<long long>(ia));
      vision::write_png(png_base + buf, render_field(a, f, "pair " + std::to_string(ia) + "-" + std::to_string(ib), o.arrow_scale));
    }
    last = f;
    last_a = a;
    last_match = s.match;
  };

  const std::int64_t expected = two_images ? 1 : std::max<std::int64_t>(0, src->selected_count() - o.gap);
  vision::Progress bar("piv", o.ensemble ? static_cast<std::int64_t>(p.windows_px.size()) : expected,
                       o.ensemble ? "passes" : "pairs", o.in.quiet);
  piv::FloatImage a, b;
  try {
    if (two_images) {
      piv::to_float(fa.pixels.view(), fa.bit_depth, a);
      piv::to_float(fb.pixels.view(), fb.bit_depth, b);
      piv::PivSummary s;
      const auto f = analyzer.analyze(a, b, mask_for(a, b), &s);
      handle(a, f, s, 0, 1);
      bar.update(1);
    } else if (o.ensemble) {
      // Each pass reads the movie again (streaming), summing correlation planes.
      std::deque<std::pair<std::int64_t, piv::FloatImage>> ring;
      std::int64_t first_a = -1, last_b = -1, pair_frames = 1, pass = 0;
      vision::Frame fr;
      const auto pairs = [&](std::int64_t k, piv::FloatImage& pa, piv::FloatImage& pb) {
        if (k == 0) {
          if (pass > 0) src = vision::prefetch(open_input(o.in));
          bar.update(pass++);
          ring.clear();
        }
        vision::throw_if_interrupted();
        while (src->next(fr)) {
          piv::FloatImage img;
          piv::to_float(fr.pixels.view(), fr.bit_depth, img);
          ring.emplace_back(fr.index, std::move(img));
          if (static_cast<int>(ring.size()) > o.gap) {
            pa = std::move(ring.front().second);
            pb = ring.back().second;
            if (k == 0) {
              first_a = ring.front().first;
              pair_frames = ring.back().first - ring.front().first;
            }
            last_b = ring.back().first;
            ring.pop_front();
            return true;
          }
        }
        return false;
      };
      piv::PivSummary s;
      std::int64_t used = 0;
      const auto f = analyzer.analyze_ensemble(pairs, w, h, mask.empty() ? nullptr : &mask, &s, &used);
      src = vision::prefetch(open_input(o.in));
      vision::Frame first;
      if (!src->next(first)) throw Error("'" + o.in.path + "': no frames");
      piv::to_float(first.pixels.view(), first.bit_depth, a);
      // Stored as the first pair's frames; the attributes give the whole span.
      handle(a, f, s, first_a, first_a + pair_frames);
      h5.set_attrs("/piv", {{"ensemble_pairs", std::int64_t{used}}, {"ensemble_first_frame", first_a},
                            {"ensemble_last_frame", last_b}});
    } else {
      std::deque<std::pair<std::int64_t, piv::FloatImage>> ring;  // at most gap + 1 frames
      piv::PivWorkspace ws;
      vision::Frame fr;
      std::int64_t done = 0;
      while (src->next(fr)) {
        piv::FloatImage img;
        piv::to_float(fr.pixels.view(), fr.bit_depth, img);
        ring.emplace_back(fr.index, std::move(img));
        if (static_cast<int>(ring.size()) <= o.gap) continue;
        piv::PivSummary s;
        const auto f = analyzer.analyze(ring.front().second, ring.back().second,
                                        mask_for(ring.front().second, ring.back().second), &s, &ws);
        handle(ring.front().second, f, s, ring.front().first, ring.back().first);
        ring.pop_front();
        bar.update(++done);
        vision::throw_if_interrupted();
      }
    }
  } catch (const Interrupted&) {
    interrupted = true;
  }
  bar.finish();
  if (!writer) {
    if (interrupted) throw Interrupted();
    throw Error("'" + o.in.path + "': the frame range gives no pair (needs at least " + std::to_string(o.gap + 1) + " frames)");
  }
  writer->finish(last);
  auto attrs = option_attrs(o, p, cal, o.ensemble);
  attrs.push_back({"pairs", static_cast<std::int64_t>(writer->pairs())});
  attrs.push_back({"complete", std::int64_t{interrupted ? 0 : 1}});
  h5.set_attrs("/piv", attrs);
  h5.close();
  if (interrupted) {
    out.keep_partial();
    std::fprintf(stderr, "piv: interrupted after %zu pairs; kept as %s (attribute complete=0)\n", writer->pairs(),
                 out.temp_path().c_str());
    throw Interrupted();
  }
  out.commit();
  const bool single = writer->pairs() == 1;
  std::string csv = o.csv;
  if (csv.empty() && single && !o.no_pictures) csv = sibling(o.output, ".csv");
  if (!csv.empty()) piv::write_csv(csv, single ? last : writer->mean(last), "shakelab piv: " + command_line());
  std::string png;
  if (!o.no_pictures) {
    png = sibling(o.output, single ? ".png" : "_mean.png");
    vision::write_png(png, render_field(last_a, single ? last : writer->mean(last),
                                        single ? (o.ensemble ? "ensemble field" : "PIV field")
                                               : "mean of " + std::to_string(writer->pairs()) + " pairs",
                                        o.arrow_scale));
  }
  std::size_t nvalid = last.count(piv::Flag::kValid), nrep = last.count(piv::Flag::kReplaced),
              ninv = last.count(piv::Flag::kInvalid), nmask = last.count(piv::Flag::kMasked);
  std::fprintf(stderr, "piv: %zu pairs, %dx%d vectors (%d px windows, step %d px) -> %s", writer->pairs(), last.nx,
               last.ny, last.window_px, last.step_px, o.output.c_str());
  if (!csv.empty()) std::fprintf(stderr, ", %s", csv.c_str());
  if (!png.empty()) std::fprintf(stderr, ", %s", png.c_str());
  const double nall = std::max<double>(1.0, static_cast<double>(last.size()));
  std::fprintf(stderr, "\npiv: last pair: %zu valid (%.1f %%), %zu replaced (%.1f %%), %zu invalid (%.1f %%), %zu masked (%.1f %%)\n",
               nvalid, 100 * nvalid / nall, nrep, 100 * nrep / nall, ninv, 100 * ninv / nall, nmask, 100 * nmask / nall);
  if (last_match.checked > 0)
    std::fprintf(stderr, "piv: last pair: image-matching check rejected %zu valid and %zu replaced of %zu vectors\n",
                 last_match.rejected_valid, last_match.rejected_replaced, last_match.checked);
  if (masker) std::fprintf(stderr, "piv: %s\n", masker->describe().c_str());
  if (!warnings.empty())
    std::fprintf(stderr, "piv: warning (%zu of %zu pairs): %s\n", pairs_warned, writer->pairs(), warnings.front().c_str());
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
  cmd->add_option("--threads", o->piv.threads, "Worker threads (0 = all cores)")->capture_default_str();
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
