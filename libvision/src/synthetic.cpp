#include "shakelab/vision/synthetic.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace shakelab::vision {

void draw_disks(Image<std::uint8_t>& image, const std::vector<Disk>& disks, double edge_px) {
  const int w = image.width(), h = image.height();
  for (const auto& d : disks) {
    const double reach = d.radius_px + 0.5 * edge_px + 1.0;
    const int x0 = std::max(0, static_cast<int>(std::floor(d.x_px - reach)));
    const int x1 = std::min(w - 1, static_cast<int>(std::ceil(d.x_px + reach)));
    const int y0 = std::max(0, static_cast<int>(std::floor(d.y_px - reach)));
    const int y1 = std::min(h - 1, static_cast<int>(std::ceil(d.y_px + reach)));
    for (int y = y0; y <= y1; ++y) {
      auto* row = image.row(y);
      // Pixel (x, y) covers [x, x+1) x [y, y+1); its centre is at (x+0.5, y+0.5).
      const double dy = y + 0.5 - d.y_px;
      for (int x = x0; x <= x1; ++x) {
        const double dx = x + 0.5 - d.x_px;
        const double r = std::sqrt(dx * dx + dy * dy);
        double cover;
        if (edge_px <= 0)
          cover = r <= d.radius_px ? 1.0 : 0.0;
        else
          cover = std::clamp((d.radius_px - r) / edge_px + 0.5, 0.0, 1.0);
        if (cover <= 0) continue;
        row[x] = static_cast<std::uint8_t>(std::lround(row[x] + cover * (d.level - row[x])));
      }
    }
  }
}

SyntheticBed::SyntheticBed(const SyntheticBedOptions& options) : opt_(options), rng_(options.seed) {
  const double r = 0.5 * opt_.diameter_px;
  std::uniform_real_distribution<double> ux(r + 1, boundary_px() - r - 1);
  std::uniform_real_distribution<double> uy(opt_.height_px * 0.1, opt_.base_rest_row - opt_.amplitude_px - 2 * r);
  std::uniform_real_distribution<double> angle(0, 2 * std::numbers::pi);
  for (int i = 0; i < opt_.gas_particles; ++i) {
    const double a = angle(rng_);
    gas_.push_back({ux(rng_), uy(rng_), opt_.gas_speed_px_per_frame * std::cos(a),
                    opt_.gas_speed_px_per_frame * std::sin(a)});
  }
}

double SyntheticBed::base_row(double t) const {
  return opt_.base_rest_row - opt_.amplitude_px * std::sin(2 * std::numbers::pi * opt_.shake_hz * t);
}

void SyntheticBed::advance_gas_to(std::int64_t frame) {
  const double r = 0.5 * opt_.diameter_px;
  const double wall = boundary_px();
  // Gravity in px/frame^2 would make the gas collapse onto the base in this toy; the
  // gas is kept "hot" by re-randomising speeds a little at each base hit instead.
  std::normal_distribution<double> kick(0.0, 0.3 * opt_.gas_speed_px_per_frame);
  for (; gas_frame_ < frame; ++gas_frame_) {
    const double base = base_row((gas_frame_ + 1) / opt_.fps);
    for (auto& g : gas_) {
      g.x += g.vx;
      g.y += g.vy;
      if (g.x < r) g.x = 2 * r - g.x, g.vx = std::fabs(g.vx);
      if (g.x > wall - r) g.x = 2 * (wall - r) - g.x, g.vx = -std::fabs(g.vx);
      if (g.y < r) g.y = 2 * r - g.y, g.vy = std::fabs(g.vy);
      if (g.y > base - r) {
        g.y = base - r;
        g.vy = -std::fabs(g.vy) + kick(rng_);
        g.vx += kick(rng_);
        const double s = std::hypot(g.vx, g.vy);
        if (s > 0) g.vx *= opt_.gas_speed_px_per_frame / s, g.vy *= opt_.gas_speed_px_per_frame / s;
      }
    }
  }
}

void SyntheticBed::render(std::int64_t frame, Image<std::uint8_t>& out) {
  out.resize(opt_.width_px, opt_.height_px);
  out.fill(opt_.background);
  advance_gas_to(frame);
  const double t = frame / opt_.fps;
  const double base = base_row(t);
  const double d = opt_.diameter_px, r = 0.5 * d;
  disks_.clear();
  // Base plate (drawn as a bright bar below the base line) and the side walls.
  for (int y = std::max(0, static_cast<int>(base)); y < opt_.height_px; ++y)
    std::fill(out.row(y), out.row(y) + opt_.width_px, opt_.wall);
  // Wave part: columns of disks on the base (hexagonal stacking).
  const double x_begin = boundary_px();
  const double k = 2 * std::numbers::pi / (opt_.wave_length_d * d);
  const double wave = opt_.wave_amplitude_d * d * std::cos(std::numbers::pi * opt_.shake_hz * t);
  const double row_step = d * std::sqrt(3.0) / 2;
  int col = 0;
  for (double x = x_begin + r; x <= opt_.width_px - r; x += d, ++col) {
    const double surface = opt_.bed_layers * d + wave * std::cos(k * (x - x_begin));
    const int rows = std::max(1, static_cast<int>(std::floor((surface - d) / row_step)) + 1);
    for (int j = 0; j < rows; ++j) {
      const double xj = x + ((j % 2) ? 0.5 * r : 0.0);
      if (xj > opt_.width_px - r) continue;
      disks_.push_back({xj, base - r - j * row_step, r, opt_.particle});
    }
  }
  for (const auto& g : gas_) disks_.push_back({g.x, std::min(g.y, base - r), r, opt_.particle});
  draw_disks(out, disks_, 1.0);
  // Dividing wall between the two parts is not drawn: the study's cell has none.
  if (opt_.noise_sigma > 0) {
    std::mt19937_64 noise_rng(opt_.seed * 1000003ull + static_cast<std::uint64_t>(frame));
    std::normal_distribution<float> n(0.0f, static_cast<float>(opt_.noise_sigma));
    for (std::size_t i = 0; i < out.size(); ++i) {
      const float v = out.data()[i] + n(noise_rng);
      out.data()[i] = static_cast<std::uint8_t>(std::clamp(v, 0.0f, 255.0f));
    }
  }
}

}  // namespace shakelab::vision
