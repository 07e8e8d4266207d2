#include "shakelab/piv/synthetic_flow.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "shakelab/vision/error.hpp"
#include "shakelab/vision/synthetic.hpp"

namespace shakelab::piv {

const char* to_string(FlowKind k) {
  switch (k) {
    case FlowKind::kUniform: return "uniform";
    case FlowKind::kShear: return "shear";
    case FlowKind::kRotation: return "rotation";
    case FlowKind::kLambOseen: return "lamb-oseen";
    case FlowKind::kRolls: return "rolls";
  }
  return "?";
}

FlowKind parse_flow_kind(const std::string& text, const std::string& option) {
  for (auto k : {FlowKind::kUniform, FlowKind::kShear, FlowKind::kRotation, FlowKind::kLambOseen, FlowKind::kRolls})
    if (text == to_string(k)) return k;
  throw Error(option + " '" + text + "': expected uniform, shear, rotation, lamb-oseen or rolls");
}

void FlowOptions::validate() const {
  if (!(vortex_core_px > 0)) throw Error("FlowOptions::vortex_core_px: expected a vortex core radius > 0 px");
  if (rolls < 1) throw Error("FlowOptions::rolls = " + std::to_string(rolls) + ": expected at least 1 roll");
  for (double v : {u_px, v_px, shear_per_frame, omega_rad, vortex_peak_px, roll_amplitude_px})
    if (!std::isfinite(v)) throw Error("flow parameters must be finite numbers");
}

void displacement(const FlowOptions& f, int width, int height, double x, double y, double& u, double& v) {
  const double xc = 0.5 * width, yc = 0.5 * height;
  switch (f.kind) {
    case FlowKind::kUniform:
      u = f.u_px;
      v = f.v_px;
      return;
    case FlowKind::kShear:
      u = f.shear_per_frame * (y - yc);
      v = 0;
      return;
    case FlowKind::kRotation:
      u = -f.omega_rad * (y - yc);
      v = f.omega_rad * (x - xc);
      return;
    case FlowKind::kLambOseen: {
      const double dx = x - xc, dy = y - yc, r = std::hypot(dx, dy), rc = f.vortex_core_px;
      if (r < 1e-9) {
        u = v = 0;
        return;
      }
      const double ut = f.vortex_peak_px / 0.71533 * (rc / r) * (1 - std::exp(-1.25643 * r * r / (rc * rc)));
      u = -ut * dy / r;
      v = ut * dx / r;
      return;
    }
    case FlowKind::kRolls: {
      const double L = static_cast<double>(width) / f.rolls, H = height, pi = std::numbers::pi;
      const double c = f.roll_amplitude_px / std::max(pi / H, pi / L);
      u = c * (pi / H) * std::sin(pi * x / L) * std::cos(pi * y / H);
      v = -c * (pi / L) * std::cos(pi * x / L) * std::sin(pi * y / H);
      return;
    }
  }
  u = v = 0;
}

void ParticleOptions::validate() const {
  if (width_px < 8 || height_px < 8) throw Error("ParticleOptions::width_px/height_px: expected at least 8x8 px");
  // A frame is rendered as float images (several copies): 16384 x 16384 px is
  // already 1 GiB each; larger sizes only end in bad_alloc (issue 15).
  if (width_px > 16384 || height_px > 16384)
    throw Error("ParticleOptions::width_px/height_px = " + std::to_string(width_px) + "x" + std::to_string(height_px) +
                ": expected at most 16384 px each (a 16384^2 float image is 1 GiB)");
  if (!(diameter_px > 0.3 && diameter_px < 50)) throw Error("ParticleOptions::diameter_px: expected 0.3 .. 50 px");
  if (!(density_per_px2 > 0 && density_per_px2 <= 1)) throw Error("ParticleOptions::density_per_px2: expected 0 < particles per px <= 1");
  if (!(intensity_spread >= 0 && intensity_spread <= 1)) throw Error("ParticleOptions::intensity_spread: expected 0 .. 1");
  if (!(peak_level > 0 && peak_level <= 1)) throw Error("ParticleOptions::peak_level: expected 0 < level <= 1 (fraction of full scale)");
  if (!(noise_sigma >= 0)) throw Error("ParticleOptions::noise_sigma: expected >= 0 (fraction of full scale)");
  if (!(loss_fraction >= 0 && loss_fraction <= 1)) throw Error("ParticleOptions::loss_fraction: expected a fraction 0 .. 1");
  if (bit_depth < 1 || bit_depth > 16) throw Error("ParticleOptions::bit_depth: expected 1 .. 16");
  if (granular && !(disk_diameter_px >= 2)) throw Error("ParticleOptions::disk_diameter_px: expected >= 2 px");
}

namespace {

// Adds a Gaussian particle image (integrated over each pixel's area) at (px, py).
void splat(std::vector<float>& img, int w, int h, double px, double py, double sigma, double peak) {
  const int reach = static_cast<int>(std::ceil(3 * sigma)) + 1;
  const int x0 = std::max(0, static_cast<int>(std::floor(px)) - reach);
  const int x1 = std::min(w - 1, static_cast<int>(std::floor(px)) + reach);
  const int y0 = std::max(0, static_cast<int>(std::floor(py)) - reach);
  const int y1 = std::min(h - 1, static_cast<int>(std::floor(py)) + reach);
  if (x0 > x1 || y0 > y1) return;
  const double k = 1.0 / (std::sqrt(2.0) * sigma), norm = sigma * std::sqrt(std::numbers::pi / 2);
  double ex[64], ey[64];
  const int nx = std::min(64, x1 - x0 + 1), ny = std::min(64, y1 - y0 + 1);
  for (int i = 0; i < nx; ++i) ex[i] = norm * (std::erf((x0 + i + 1 - px) * k) - std::erf((x0 + i - px) * k));
  for (int j = 0; j < ny; ++j) ey[j] = norm * (std::erf((y0 + j + 1 - py) * k) - std::erf((y0 + j - py) * k));
  for (int j = 0; j < ny; ++j) {
    float* r = img.data() + static_cast<std::size_t>(y0 + j) * w + x0;
    for (int i = 0; i < nx; ++i) r[i] += static_cast<float>(peak * ex[i] * ey[j]);
  }
}

void quantise(const std::vector<float>& in, int w, int h, int bit_depth, double noise, std::mt19937_64& rng,
              vision::Image<std::uint16_t>& out) {
  out = vision::Image<std::uint16_t>(w, h);
  const double maxv = static_cast<double>((1u << bit_depth) - 1u);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double v = in[static_cast<std::size_t>(y) * w + x];
      if (noise > 0) v += noise * gauss(rng);
      out(x, y) = static_cast<std::uint16_t>(std::clamp(std::lround(v * maxv), 0L, static_cast<long>(maxv)));
    }
}

}  // namespace

SyntheticPair render_pair(const FlowOptions& flow, const ParticleOptions& o) {
  auto frames = render_frames(flow, o, 2);
  SyntheticPair out;
  out.bit_depth = o.bit_depth;
  out.a = std::move(frames[0]);
  out.b = std::move(frames[1]);
  return out;
}

std::vector<vision::Image<std::uint16_t>> render_frames(const FlowOptions& flow, const ParticleOptions& o,
                                                         int count) {
  flow.validate();
  o.validate();
  if (count < 2) throw Error("render_frames count = " + std::to_string(count) + ": expected at least 2 frames");
  const int w = o.width_px, h = o.height_px;
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const std::size_t npx = static_cast<std::size_t>(w) * h;
  std::vector<std::vector<float>> img(static_cast<std::size_t>(count), std::vector<float>(npx, 0.0f));
  const double c = 0.5 * (count - 1);
  // Mid-point positions cover the image plus a margin wide enough for particles
  // moving in and out across the edges.
  double umax = 0;
  for (int k = 0; k <= 16; ++k)
    for (int j = 0; j <= 16; ++j) {
      double u, v;
      displacement(flow, w, h, w * k / 16.0, h * j / 16.0, u, v);
      umax = std::max({umax, std::abs(u), std::abs(v)});
    }
  const double margin = (c + 0.5) * umax + (o.granular ? o.disk_diameter_px : 3 * o.diameter_px) + 2;
  if (!o.granular) {
    const double sigma = o.diameter_px / 4.0;  // e^-2 diameter = 4 sigma
    const double area = (w + 2 * margin) * (h + 2 * margin);
    const auto particles = static_cast<std::size_t>(std::lround(o.density_per_px2 * area));
    for (std::size_t i = 0; i < particles; ++i) {
      const double px = -margin + unit(rng) * (w + 2 * margin), py = -margin + unit(rng) * (h + 2 * margin);
      const double peak = o.peak_level * (1 - o.intensity_spread * unit(rng));
      // Out-of-plane loss: a lost particle is visible in one frame only.
      const bool lost = unit(rng) < o.loss_fraction;
      const int only = lost ? static_cast<int>(unit(rng) * count) : -1;
      double u, v;
      displacement(flow, w, h, px, py, u, v);
      for (int k = 0; k < count; ++k)
        if (!lost || k == std::min(only, count - 1))
          splat(img[static_cast<std::size_t>(k)], w, h, px + (k - c) * u, py + (k - c) * v, sigma, peak);
    }
  } else {
    // Densely packed disks (hexagonal packing with jitter): glass and steel balls.
    const double d = o.disk_diameter_px, s = 1.04 * d, rs = s * std::sqrt(3.0) / 2;
    std::vector<std::vector<vision::Disk>> disks(static_cast<std::size_t>(count));
    std::normal_distribution<double> jitter(0.0, 0.03 * d);
    int row = 0;
    for (double y = -margin; y < h + margin; y += rs, ++row)
      for (double x = -margin + (row % 2) * 0.5 * s; x < w + margin; x += s) {
        const double px = x + jitter(rng), py = y + jitter(rng);
        const std::uint8_t level = unit(rng) < 0.5 ? 150 : 235;
        double u, v;
        displacement(flow, w, h, px, py, u, v);
        for (int k = 0; k < count; ++k)
          disks[static_cast<std::size_t>(k)].push_back({px + (k - c) * u, py + (k - c) * v, 0.47 * d, level});
      }
    for (int k = 0; k < count; ++k) {
      vision::Image<std::uint8_t> im(w, h, 20);
      vision::draw_disks(im, disks[static_cast<std::size_t>(k)]);
      for (std::size_t q = 0; q < npx; ++q) img[static_cast<std::size_t>(k)][q] = im.data()[q] / 255.0f;
    }
  }
  std::vector<vision::Image<std::uint16_t>> out(static_cast<std::size_t>(count));
  for (int k = 0; k < count; ++k)
    quantise(img[static_cast<std::size_t>(k)], w, h, o.bit_depth, o.noise_sigma, rng, out[static_cast<std::size_t>(k)]);
  return out;
}

VectorField truth_field(const FlowOptions& flow, int width, int height, int step_px) {
  SHAKELAB_ASSERT(step_px >= 1);
  VectorField f;
  f.resize(std::max(1, width / step_px), std::max(1, height / step_px));
  f.window_px = 0;
  f.step_px = step_px;
  for (int ix = 0; ix < f.nx; ++ix) f.x_px.push_back((ix + 0.5) * step_px);
  for (int iy = 0; iy < f.ny; ++iy) f.y_px.push_back((iy + 0.5) * step_px);
  for (int iy = 0; iy < f.ny; ++iy)
    for (int ix = 0; ix < f.nx; ++ix) {
      double u, v;
      displacement(flow, width, height, f.x_px[ix], f.y_px[iy], u, v);
      f.u[f.at(ix, iy)] = static_cast<float>(u);
      f.v[f.at(ix, iy)] = static_cast<float>(v);
      f.peak_ratio[f.at(ix, iy)] = 1000.0f;
      f.correlation[f.at(ix, iy)] = 1.0f;
    }
  return f;
}

}  // namespace shakelab::piv
