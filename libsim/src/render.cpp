#include "shakelab/sim/render.hpp"

#include <algorithm>
#include <numeric>
#include <random>

#include "shakelab/vision/error.hpp"

namespace shakelab::sim {

namespace {
void check_level(int v, const char* option) {
  if (v < 0 || v > 255)
    throw Error(std::string(option) + " = " + std::to_string(v) + ": expected a grey level 0..255");
}
}  // namespace

void RenderOptions::validate() const {
  if (width_px < 16 || width_px > 16384)
    throw Error("RenderOptions::width_px = " + std::to_string(width_px) + ": expected 16..16384 px");
  if (height_px != 0 && (height_px < 16 || height_px > 16384))
    throw Error("RenderOptions::height_px = " + std::to_string(height_px) + ": expected 0 (from the box) or 16..16384 px");
  if (!(px_per_diameter >= 0) || px_per_diameter > 1000)
    throw Error("RenderOptions::px_per_diameter = " + std::to_string(px_per_diameter) + ": expected 0 (from the width) or a scale > 0 px");
  if (margin_px < 0) throw Error("RenderOptions::margin_px = " + std::to_string(margin_px) + ": expected >= 0 px");
  if (base_thickness_px < 0 || wall_px < 0)
    throw Error("RenderOptions::base_thickness_px / RenderOptions::wall_px: expected thicknesses >= 0 px");
  check_level(background, "RenderOptions::background");
  check_level(glass, "RenderOptions::glass");
  check_level(steel, "RenderOptions::steel");
  check_level(container, "RenderOptions::container");
  if (!(edge_px >= 0) || edge_px > 20)
    throw Error("RenderOptions::edge_px = " + std::to_string(edge_px) + ": expected a ramp width 0..20 px");
  if (!(noise_sigma >= 0) || noise_sigma > 100)
    throw Error("RenderOptions::noise_sigma = " + std::to_string(noise_sigma) + ": expected 0..100 grey levels");
  if (!(std::fabs(gradient_x) <= 1) || !(std::fabs(gradient_z) <= 1))
    throw Error("RenderOptions::gradient_x/gradient_z: expected relative changes between -1 and 1");
}

Camera make_camera(const SimHeader& h, const RenderOptions& o) {
  o.validate();
  Camera c;
  c.width_px = o.width_px;
  const double cells_d = h.box_length_m / h.particle_diameter_m;
  c.diameter_px = o.px_per_diameter > 0 ? o.px_per_diameter : (o.width_px - 2.0 * o.margin_px) / cells_d;
  if (!(c.diameter_px > 0))
    throw Error("RenderOptions::width_px = " + std::to_string(o.width_px) + " with RenderOptions::margin_px = " +
                std::to_string(o.margin_px) + ": no room for the cell");
  c.px_per_m = c.diameter_px / h.particle_diameter_m;
  c.x0_px = o.margin_px;
  const double cell_px = h.box_length_m * c.px_per_m;
  if (c.x0_px + cell_px > o.width_px + 1e-6)
    throw Error("RenderOptions::px_per_diameter = " + std::to_string(c.diameter_px) + ": the " + std::to_string(cells_d) +
                " d long cell needs " + std::to_string(static_cast<int>(std::ceil(c.x0_px + cell_px))) +
                " px but frames are " + std::to_string(o.width_px) + " px wide (RenderOptions::width_px)");
  const double a_px = h.amplitude_m * c.px_per_m, h_px = h.box_height_m * c.px_per_m;
  if (o.height_px > 0) {
    c.height_px = o.height_px;
    c.base_row_px = std::isnan(o.base_row_px) ? o.height_px - o.margin_px - o.base_thickness_px - a_px : o.base_row_px;
  } else {
    // Lid at its highest just below the top margin, base plate at its lowest above
    // the bottom margin.
    c.base_row_px = std::isnan(o.base_row_px) ? o.margin_px + o.wall_px + h_px + a_px : o.base_row_px;
    c.height_px = static_cast<int>(std::ceil(c.base_row_px + a_px + o.base_thickness_px + o.margin_px));
  }
  if (c.height_px < 16 || c.height_px > 16384)
    throw Error("rendered frame height " + std::to_string(c.height_px) + " px is out of range 16..16384 "
                "(set RenderOptions::height_px or RenderOptions::px_per_diameter)");
  return c;
}

Renderer::Renderer(const SimHeader& header, std::vector<std::uint8_t> species, const RenderOptions& options)
    : header_(header), species_(std::move(species)), opt_(options), camera_(make_camera(header, options)) {
  order_.resize(species_.size());
  col_gain_.assign(static_cast<std::size_t>(camera_.width_px), 0.0f);
  row_gain_.assign(static_cast<std::size_t>(camera_.height_px), 0.0f);
  for (int x = 0; x < camera_.width_px; ++x)
    col_gain_[static_cast<std::size_t>(x)] =
        static_cast<float>(opt_.gradient_x * ((x + 0.5) / camera_.width_px - 0.5));
  for (int y = 0; y < camera_.height_px; ++y)
    row_gain_[static_cast<std::size_t>(y)] =
        static_cast<float>(opt_.gradient_z * (0.5 - (y + 0.5) / camera_.height_px));
  if (opt_.noise_sigma > 0 && !opt_.binary) {
    // 65536 normal samples (fixed seed: the table is the same in every run); each
    // pixel adds one picked by the per-frame stream. Sampling a table is ~5x cheaper
    // than drawing a fresh normal per pixel and indistinguishable for sensor noise.
    std::mt19937_64 rng(0x5EED5EEDull);
    std::normal_distribution<float> n(0.0f, static_cast<float>(opt_.noise_sigma));
    noise_.resize(65536);
    for (auto& v : noise_) v = n(rng);
  }
}

namespace {
// Fraction of the pixel interval [p, p+1) inside [a, b); binary: whether the pixel
// centre p + 0.5 is.
inline double cover_1d(int p, double a, double b, bool binary) {
  if (binary) return (p + 0.5 >= a && p + 0.5 < b) ? 1.0 : 0.0;
  return std::clamp(std::min(b, p + 1.0) - std::max(a, static_cast<double>(p)), 0.0, 1.0);
}

// Axis-aligned rectangle [x0, x1) x [y0, y1) in continuous px, blended with its area
// coverage of each pixel (binary: pixel centres inside).
void fill_rect(vision::Image<std::uint8_t>& img, double x0, double x1, double y0, double y1, int level,
               bool binary) {
  const int c0 = std::max(0, static_cast<int>(std::floor(x0)));
  const int c1 = std::min(img.width(), static_cast<int>(std::ceil(x1)));
  const int r0 = std::max(0, static_cast<int>(std::floor(y0)));
  const int r1 = std::min(img.height(), static_cast<int>(std::ceil(y1)));
  for (int y = r0; y < r1; ++y) {
    const double cy = cover_1d(y, y0, y1, binary);
    if (cy <= 0) continue;
    auto* row = img.row(y);
    for (int x = c0; x < c1; ++x) {
      const double c = cy * cover_1d(x, x0, x1, binary);
      if (c <= 0) continue;
      row[x] = static_cast<std::uint8_t>(std::lround(row[x] + c * (level - row[x])));
    }
  }
}

// splitmix64 (Steele, Lea & Flood 2014): a fast, well-mixed stream per frame.
inline std::uint64_t splitmix64(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
}  // namespace

void Renderer::draw_container(double box_z_m, vision::Image<std::uint8_t>& out) const {
  const Camera& c = camera_;
  const int level = opt_.binary ? 255 : opt_.container;
  const double left = c.column(0.0), right = c.column(header_.box_length_m);
  const double base = c.row(box_z_m), lid = c.row(box_z_m + header_.box_height_m);
  const double outer_l = left - opt_.wall_px, outer_r = right + opt_.wall_px;
  const double bottom = base + opt_.base_thickness_px, top = lid - opt_.wall_px;
  fill_rect(out, outer_l, outer_r, base, bottom, level, opt_.binary);  // base plate
  fill_rect(out, outer_l, outer_r, top, lid, level, opt_.binary);      // lid
  fill_rect(out, outer_l, left, top, bottom, level, opt_.binary);      // left wall
  fill_rect(out, right, outer_r, top, bottom, level, opt_.binary);     // right wall
}

void Renderer::finish(std::int64_t frame, vision::Image<std::uint8_t>& out) const {
  const bool gradient = opt_.gradient_x != 0 || opt_.gradient_z != 0;
  const bool noise = opt_.noise_sigma > 0;
  if (opt_.binary || (!gradient && !noise)) return;
  std::uint64_t state = opt_.seed * 0xD1B54A32D192ED03ull ^ (static_cast<std::uint64_t>(frame) + 1) * 0x8CB92BA72F3D8DD7ull;
  const float* table = noise_.data();
  for (int y = 0; y < out.height(); ++y) {
    auto* row = out.row(y);
    const float rg = 1.0f + row_gain_[static_cast<std::size_t>(y)];
    std::uint64_t bits = 0;
    for (int x = 0; x < out.width(); ++x) {
      float v = gradient ? row[x] * (rg + col_gain_[static_cast<std::size_t>(x)]) : static_cast<float>(row[x]);
      if (noise) {
        // One 64-bit draw gives four 16-bit indices into the table of normal samples.
        if ((x & 3) == 0) bits = splitmix64(state);
        v += table[bits & 0xFFFF];
        bits >>= 16;
      }
      row[x] = static_cast<std::uint8_t>(std::clamp(v + 0.5f, 0.0f, 255.0f));
    }
  }
}

void Renderer::render(const float* xyz, double box_z_m, std::int64_t frame, vision::Image<std::uint8_t>& out) {
  const Camera& c = camera_;
  out.resize(c.width_px, c.height_px);
  out.fill(static_cast<std::uint8_t>(opt_.binary ? 0 : opt_.background));
  if (opt_.draw_container) draw_container(box_z_m, out);
  // Far to near: largest y (depth from the front wall) first, nearest drawn last.
  std::iota(order_.begin(), order_.end(), 0u);
  std::sort(order_.begin(), order_.end(), [xyz](std::uint32_t a, std::uint32_t b) {
    return xyz[3 * a + 1] > xyz[3 * b + 1] || (xyz[3 * a + 1] == xyz[3 * b + 1] && a < b);
  });
  disks_.clear();
  const double r = 0.5 * c.diameter_px;
  for (const std::uint32_t i : order_) {
    const int level = opt_.binary ? 255 : (species_[i] == kSteel ? opt_.steel : opt_.glass);
    disks_.push_back({c.column(xyz[3 * i]), c.row(xyz[3 * i + 2]), r, static_cast<std::uint8_t>(level)});
  }
  vision::draw_disks(out, disks_, opt_.binary ? 0.0 : opt_.edge_px);
  finish(frame, out);
}

SimRenderer::SimRenderer(const std::string& path, const RenderOptions& options)
    : file_(path), renderer_(file_.header(), file_.species(), options) {
  if (!file_.has_snapshots())
    throw Error("simulation file '" + path + "' has no snapshots (/sim/snapshots): "
                "run 'shakelab simulate' with --frames-fps to record frames");
}

void SimRenderer::render(std::int64_t frame, vision::Image<std::uint8_t>& out) {
  if (frame < 0 || frame >= file_.frame_count())
    throw Error("frame " + std::to_string(frame) + " is outside the " + std::to_string(file_.frame_count()) +
                " snapshots of '" + file_.path() + "'");
  file_.read_positions(frame, xyz_);
  renderer_.render(xyz_.data(), file_.box_z_m()[static_cast<std::size_t>(frame)], frame, out);
}

RenderedSource::RenderedSource(const std::string& path, const vision::SourceOptions& source,
                               const RenderOptions& render)
    : renderer_(std::make_unique<SimRenderer>(path, render)), opt_(source) {
  info_.path = path;
  info_.kind = "simulation";
  info_.codec = "rendered";
  info_.frame_count = renderer_->frame_count();
  info_.width = renderer_->camera().width_px;
  info_.height = renderer_->camera().height_px;
  info_.bit_depth = 8;
  info_.stored_fps = renderer_->fps();
  info_.drive_hz = renderer_->file().header().shake_hz;
  opt_.validate(info_);
  next_ = opt_.range.first;
  stop_ = opt_.range.last < 0 ? info_.frame_count : std::min(opt_.range.last, info_.frame_count);
  selected_ = stop_ > next_ ? (stop_ - next_ + opt_.range.step - 1) / opt_.range.step : 0;
  fps_ = opt_.fps > 0 ? opt_.fps : info_.stored_fps;
}

bool RenderedSource::next(vision::Frame& out) {
  if (next_ >= stop_) return false;
  renderer_->render(next_, image_);
  const int x0 = opt_.roi ? opt_.roi->x : 0, y0 = opt_.roi ? opt_.roi->y : 0;
  out.pixels.resize(width(), height());
  for (int y = 0; y < height(); ++y) {
    const std::uint8_t* src = image_.row(y0 + y) + x0;
    std::copy(src, src + width(), out.pixels.row(y));
  }
  out.index = next_;
  out.time_s = opt_.fps > 0 ? static_cast<double>(next_) / opt_.fps
                            : renderer_->file().time_s()[static_cast<std::size_t>(next_)];
  out.bit_depth = 8;
  next_ += opt_.range.step;
  return true;
}

}  // namespace shakelab::sim
