#include "common.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>

#include "guard.hpp"
#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/parse.hpp"
#include "shakelab/sim/particle_symmetry.hpp"
#include "shakelab/vision/symmetry.hpp"

namespace shakelab::tools {
namespace {
std::string g_command_line;
}

const std::string& command_line() { return g_command_line; }
void set_command_line(int argc, const char* const* argv) {
  g_command_line = vision::join_command_line(argc, argv);
}

vision::SourceOptions InputOptions::to_source_options() const {
  vision::SourceOptions s;
  if (!frames.empty()) s.range = vision::parse_frame_range(frames, "--frames");
  if (!roi.empty()) s.roi = vision::parse_rect(roi, "--roi");
  if (fps < 0) throw Error("--fps " + std::to_string(fps) + ": expected a rate > 0 in frames/s");
  s.fps = fps;
  s.allow_truncated = allow_truncated;
  s.channel = vision::parse_channel(channel, "--channel");
  return s;
}

void add_input_options(CLI::App* cmd, InputOptions& opt, bool positional_optional) {
  auto* p = cmd->add_option("MOVIE", opt.path,
                            "Input: video (AVI/MP4/MKV), image directory or printf pattern "
                            "(frames/img_%05d.tif), HDF5 stack (file.h5[:/dataset]), or a "
                            "simulation file (rendered on the fly, see --render-...)");
  if (!positional_optional) p->required();
  cmd->add_option("--frames", opt.frames, "Frame range START:STOP[:STEP] (STOP exclusive), e.g. 100:2000:2");
  cmd->add_option("--roi", opt.roi, "Region of interest x,y,w,h in pixels of the full frame");
  cmd->add_option("--fps", opt.fps,
                  "Recording frame rate in frames/s (high-speed files often store a playback rate)")
      ->check(positive_number());
  cmd->add_option("--bit-depth", opt.bit_depth,
                  "Significant bits per pixel (e.g. 12 for 12-bit data in 16-bit TIFF); default: from the file")
      ->check(CLI::Range(1, 16));
  cmd->add_flag("--allow-truncated", opt.allow_truncated,
                "Process the readable frames of a truncated video instead of failing");
  cmd->add_flag("-q,--quiet", opt.quiet, "No progress bar");
  cmd->add_option("--channel", opt.channel,
                  "Colour input: luma (grey conversion), or one channel r, g or b (e.g. yellow particles: r or g)")
      ->capture_default_str();
  add_render_options(cmd, opt.render);
}

void add_render_options(CLI::App* cmd, sim::RenderOptions& o) {
  auto* g = cmd->add_option_group("Rendering", "Camera settings used when the input is a simulation file");
  g->add_option("--render-width", o.width_px, "Rendered frame width in px")->capture_default_str();
  g->add_option("--render-height", o.height_px, "Rendered frame height in px (0: from the box height)")
      ->capture_default_str();
  g->add_option("--render-px-per-d", o.px_per_diameter,
                "Pixels per particle diameter (0: the cell length fills the width less the margins)")
      ->capture_default_str();
  g->add_option("--render-margin", o.margin_px, "Frame edge to left wall (and top margin), px")->capture_default_str();
  g->add_option("--render-base-row", o.base_row_px,
                "Image row of the base surface at rest (default: lowest that keeps the base plate in frame)");
  g->add_option("--render-base-px", o.base_thickness_px, "Base plate thickness in px")->capture_default_str();
  g->add_option("--render-wall-px", o.wall_px, "Side wall and lid thickness in px")->capture_default_str();
  g->add_option("--render-background", o.background, "Background grey level (0..255)")->capture_default_str();
  g->add_option("--render-glass", o.glass, "Glass sphere grey level (0..255)")->capture_default_str();
  g->add_option("--render-steel", o.steel, "Steel sphere grey level (0..255)")->capture_default_str();
  g->add_option("--render-container", o.container, "Walls, base and lid grey level (0..255)")->capture_default_str();
  g->add_option("--render-edge", o.edge_px, "Soft edge: ramp width of disk outlines in px (0: hard)")
      ->capture_default_str();
  g->add_option("--render-noise", o.noise_sigma, "Sensor noise s.d. in grey levels (0: none)")->capture_default_str();
  g->add_option("--render-gradient-x", o.gradient_x, "Lighting: relative brightness change left to right (0.1 = 10%)")
      ->capture_default_str();
  g->add_option("--render-gradient-z", o.gradient_z, "Lighting: relative brightness change bottom to top")
      ->capture_default_str();
  g->add_option("--render-seed", o.seed, "Noise seed")->capture_default_str();
  g->add_flag("--render-binary", o.binary, "Exact binary disks (particles and container 255, background 0)");
  g->add_flag_function("--render-no-container", [&o](std::int64_t) { o.draw_container = false; },
              "Do not draw the walls, base and lid");
}

void add_binarize_options(CLI::App* cmd, vision::BinarizeOptions& opt, std::string& method) {
  cmd->add_option("--threshold", method, "Threshold method: otsu (per frame), fixed, adaptive")
      ->capture_default_str();
  cmd->add_option("--level", opt.level, "Fixed threshold as a fraction of full scale (0..1)")
      ->capture_default_str();
  cmd->add_option("--block", opt.block_px, "Adaptive: neighbourhood size in px (odd)")
      ->capture_default_str();
  cmd->add_option("--offset", opt.offset,
                  "Adaptive: margin above the local mean, fraction of full scale")
      ->capture_default_str();
  cmd->add_flag("--invert", opt.invert, "Particles are dark on a bright background");
  cmd->add_option("--open", opt.open_radius_px, "Morphological opening radius in px (removes specks)")
      ->capture_default_str();
  cmd->add_option("--close", opt.close_radius_px, "Morphological closing radius in px (fills holes)")
      ->capture_default_str();
}

namespace {
// Applies a --bit-depth override on top of any source.
class BitDepthOverride : public vision::FrameSource {
 public:
  BitDepthOverride(std::unique_ptr<vision::FrameSource> inner, int bits)
      : inner_(std::move(inner)), info_(inner_->info()), bits_(bits) {
    info_.bit_depth = bits;
  }
  const vision::MovieInfo& info() const override { return info_; }
  bool next(vision::Frame& f) override {
    if (!inner_->next(f)) return false;
    f.bit_depth = bits_;
    return true;
  }
  std::int64_t selected_count() const override { return inner_->selected_count(); }
  std::int64_t frames_lost() const override { return inner_->frames_lost(); }
  double fps() const override { return inner_->fps(); }
  int width() const override { return inner_->width(); }
  int height() const override { return inner_->height(); }

 private:
  std::unique_ptr<vision::FrameSource> inner_;
  vision::MovieInfo info_;
  int bits_;
};
}  // namespace

std::unique_ptr<vision::FrameSource> open_input(const InputOptions& opt) {
  if (opt.path.empty()) throw Error("no input movie given (MOVIE)");
  std::unique_ptr<vision::FrameSource> src;
  if (sim::is_simulation_file(opt.path))
    src = std::make_unique<sim::RenderedSource>(opt.path, opt.to_source_options(), opt.render);
  else
    src = vision::open_movie(opt.path, opt.to_source_options());
  // Notes from the source (e.g. a numbering gap that ended an image sequence).
  if (!src->info().warning.empty()) std::fprintf(stderr, "shakelab: warning: %s\n", src->info().warning.c_str());
  if (opt.bit_depth > 0 && opt.bit_depth != src->info().bit_depth) {
    if (opt.bit_depth > src->info().bit_depth)
      throw Error("--bit-depth " + std::to_string(opt.bit_depth) + ": '" + opt.path +
                  "' stores only " + std::to_string(src->info().bit_depth) + "-bit pixels");
    src = std::make_unique<BitDepthOverride>(std::move(src), opt.bit_depth);
  }
  return src;
}

vision::Provenance provenance_for(const vision::FrameSource& src) {
  return {command_line(), src.info().path, src.fps()};
}

std::string sibling(const std::string& path, const std::string& suffix) {
  std::filesystem::path p(path);
  // A PNG sequence ("dir/f_%05d.png" or "dir/"): name the sibling after the pattern
  // without its printf field ("dir/f_mean.csv"), or after the directory.
  if (!path.empty() && path.back() == '/') return (p.parent_path().parent_path() / (p.parent_path().filename().string() + suffix)).string();
  std::string stem = p.stem().string();
  if (const auto pct = stem.find('%'); pct != std::string::npos) {
    auto end = stem.find('d', pct);
    end = end == std::string::npos ? stem.size() : end + 1;
    auto begin = pct;
    while (begin > 0 && (stem[begin - 1] == '_' || stem[begin - 1] == '-' || stem[begin - 1] == '.')) --begin;
    stem.erase(begin, end - begin);
    if (stem.empty()) stem = "frames";
  }
  return (p.parent_path() / (stem + suffix)).string();
}

void add_bed_weight_options(CLI::App* cmd, BedWeightOptions& opt, const std::string& signals) {
  cmd->add_option("--bed-weight", opt.weight,
                  "How " + signals + " weigh a row: coverage (its covered fraction c), line (-ln(1 - c), the "
                  "line-of-sight grain density through the cell's depth), or auto (line for cells at least 2 d "
                  "deep: the depth a simulation file or a rendered HDF5 stack records, or the cell_depth_d line of a "
                  "rendered movie's camera sidecar NAME_camera.txt, else a movie's --cell-depth-d; else coverage)")
      ->capture_default_str()->check(CLI::IsMember({"auto", "coverage", "line"}));
  cmd->add_option("--cell-depth-d", opt.cell_depth_d,
                  "Depth of the cell (front to back), particle diameters, for --bed-weight auto on a movie: footage "
                  "of a deep cell (the study's Hele-Shaw cell is 5.5 d) should give it, else a movie is weighed by "
                  "coverage; a file that records its depth (simulation files, stacks from render -o x.h5, movies with "
                  "render's camera sidecar): that depth (a value differing by more than 1 % is refused)")
      ->type_name("D")->each([&opt](const std::string&) { opt.cell_depth_given = true; });
}

namespace {
// The value of `key = value` in a camera sidecar (`render`'s NAME_camera.txt; text after
// '#' is a comment), or nothing where the file or the key is absent.
std::optional<std::string> camera_sidecar_value(const std::string& sidecar, const std::string& key) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(sidecar, ec)) return std::nullopt;
  std::ifstream f(sidecar);
  if (!f) throw Error("cannot read '" + sidecar + "' (a camera sidecar written by `shakelab render`)");
  std::string line;
  while (std::getline(f, line)) {
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    const auto eq = line.find('=');
    if (eq == std::string::npos) continue;
    const auto trim = [](std::string t) {
      const auto b = t.find_first_not_of(" \t\r"), e = t.find_last_not_of(" \t\r");
      return b == std::string::npos ? std::string() : t.substr(b, e - b + 1);
    };
    if (trim(line.substr(0, eq)) == key) return trim(line.substr(eq + 1));
  }
  return std::nullopt;
}

// A depth in particle diameters as text: a positive finite number, else nothing.
std::optional<double> positive_depth(const std::string& t) {
  char* end = nullptr;
  const double d = std::strtod(t.c_str(), &end);
  if (end == t.c_str() || *end != '\0' || !std::isfinite(d) || !(d > 0)) return std::nullopt;
  return d;
}
}  // namespace

BedWeightChoice choose_bed_weight(const BedWeightOptions& opt, const sim::SimHeader* header, const std::string& path) {
  BedWeightChoice c;
  if (opt.cell_depth_given || !opt.cell_depth_d.empty()) {
    const auto d = positive_depth(opt.cell_depth_d);
    if (!d)
      throw Error("--cell-depth-d '" + opt.cell_depth_d + "': expected the cell's depth in particle diameters, a "
                  "positive finite number (e.g. 5.5)");
    c.cell_depth_d = *d;
    c.depth_source = "given";
  }
  // The depth a file records: a simulation file's box, the /frames attribute
  // cell_depth_d that `render -o x.h5` writes onto an HDF5 stack, or, for a movie in
  // any other format (.mkv, .avi, PNG frames), the `cell_depth_d = ...` line of the
  // camera sidecar `render` wrote beside it (NAME_camera.txt).
  double recorded = std::numeric_limits<double>::quiet_NaN();
  std::string recorded_in, recorded_file = path;
  std::string stack_file, stack_dataset;  // "x.h5" or "x.h5:/dataset": the stack that is read
  vision::split_hdf5_path(path, stack_file, stack_dataset);
  if (stack_dataset.empty()) stack_dataset = "/frames";
  if (header) {
    recorded = sim::cell_depth_d(*header);
    recorded_in = "simulation file";
  } else if (vision::is_hdf5_file(stack_file)) {
    const vision::H5Reader r(stack_file);
    if (r.exists(stack_dataset) && r.has_attr(stack_dataset, "cell_depth_d")) {
      recorded = r.attr_double(stack_dataset, "cell_depth_d");
      recorded_in = "movie metadata";
      recorded_file = stack_file;
      if (!std::isfinite(recorded) || !(recorded > 0))
        throw Error("'" + stack_file + "': its " + stack_dataset +
                    " attribute cell_depth_d is not a positive depth in particle diameters");
    }
  } else if (!path.empty()) {
    const std::string sidecar = side_output_path("render", "camera", path);
    const std::optional<std::string> text = camera_sidecar_value(sidecar, "cell_depth_d");
    if (text) {
      const auto d = positive_depth(*text);
      if (!d)
        throw Error("'" + sidecar + "' (the camera sidecar of '" + path + "'): cell_depth_d = '" + *text +
                    "' is not a positive depth in particle diameters; fix or remove the line, or move the file away");
      recorded = *d;
      recorded_in = "camera sidecar";
      recorded_file = sidecar;
    }
  }
  if (!recorded_in.empty()) {
    if (c.depth_source == "given" && !(std::abs(c.cell_depth_d - recorded) <= 0.01 * recorded)) {
      char rec[32];
      std::snprintf(rec, sizeof rec, "%.6g", recorded);
      throw Error("--cell-depth-d " + opt.cell_depth_d + " disagrees with the cell depth recorded in '" +
                  recorded_file + "' (" + recorded_in + "), " + rec + " d (more than 1 % apart): leave the option out");
    }
    c.cell_depth_d = recorded;
    c.depth_source = std::isfinite(recorded) ? recorded_in : "";
  }
  c.line_density = opt.weight == "line" ||
                   (opt.weight == "auto" && vision::bed_line_density_for_depth(c.cell_depth_d));
  return c;
}

void write_bed_weight_attrs(vision::H5Writer& h5, const std::string& g, const BedWeightChoice& c) {
  vision::Attrs a{{"bed_weight", std::string(c.line_density ? "line" : "coverage")}};
  if (std::isfinite(c.cell_depth_d)) {
    a.push_back({"cell_depth_d", c.cell_depth_d});
    a.push_back({"cell_depth_source", c.depth_source});
  }
  h5.set_attrs(g, a);
}

}  // namespace shakelab::tools
