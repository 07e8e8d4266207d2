#include "shakelab/vision/auto_mask.hpp"

#include <algorithm>
#include <string>
#include <vector>

#include "shakelab/vision/error.hpp"

namespace shakelab::vision {

void AutoMaskOptions::validate() const {
  const auto bad = [](const std::string& field, double v, const std::string& rule) {
    throw Error("auto mask option " + field + " = " + std::to_string(v) + ": " + rule);
  };
  if (!(static_sd >= 0 && static_sd < 1)) bad("static_sd", static_sd, "expected in [0, 1) of full scale");
  if (pair_box_px < 3 || pair_box_px % 2 == 0) bad("pair_box_px", pair_box_px, "expected an odd size >= 3 px");
  if (!(pair_diff_factor > 0)) bad("pair_diff_factor", pair_diff_factor, "expected > 0");
  if (!(pair_texture_factor > 0)) bad("pair_texture_factor", pair_texture_factor, "expected > 0");
  if (margin_px < 0) bad("margin_px", margin_px, "expected >= 0 px");
}

void TemporalStats::add(ImageView<float> f) {
  if (count_ == 0) {
    mean_ = Image<double>(f.width(), f.height(), 0.0);
    m2_ = Image<double>(f.width(), f.height(), 0.0);
  } else if (f.width() != mean_.width() || f.height() != mean_.height()) {
    throw Error("temporal statistics: frame of " + std::to_string(f.width()) + "x" + std::to_string(f.height()) +
                " px after frames of " + std::to_string(mean_.width()) + "x" + std::to_string(mean_.height()) + " px");
  }
  ++count_;
  for (int y = 0; y < f.height(); ++y) {
    const float* r = f.row(y);
    double* m = mean_.row(y);
    double* q = m2_.row(y);
    for (int x = 0; x < f.width(); ++x) {
      const double d = r[x] - m[x];
      m[x] += d / static_cast<double>(count_);
      q[x] += d * (r[x] - m[x]);
    }
  }
}

Image<float> TemporalStats::std_dev() const {
  Image<float> sd(m2_.width(), m2_.height());
  for (std::size_t i = 0; i < sd.size(); ++i)
    sd.data()[i] = count_ > 0 ? static_cast<float>(std::sqrt(m2_.data()[i] / static_cast<double>(count_))) : 0.0f;
  return sd;
}

Image<std::uint8_t> static_mask_from_std(const Image<float>& sd, double level) {
  Image<std::uint8_t> m(sd.width(), sd.height(), 0);
  for (std::size_t i = 0; i < sd.size(); ++i) m.data()[i] = sd.data()[i] < level ? 1 : 0;
  return m;
}

namespace {
// Box mean over a (2r+1)^2 neighbourhood (clamped at the borders) via an integral image.
Image<double> box_mean(const Image<double>& in, int r) {
  const int w = in.width(), h = in.height();
  std::vector<double> s(static_cast<std::size_t>(w + 1) * (h + 1), 0.0);
  const auto S = [&](int x, int y) -> double& { return s[static_cast<std::size_t>(y) * (w + 1) + x]; };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) S(x + 1, y + 1) = in(x, y) + S(x, y + 1) + S(x + 1, y) - S(x, y);
  Image<double> out(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int x0 = std::max(0, x - r), x1 = std::min(w, x + r + 1), y0 = std::max(0, y - r), y1 = std::min(h, y + r + 1);
      out(x, y) = (S(x1, y1) - S(x0, y1) - S(x1, y0) + S(x0, y0)) / ((x1 - x0) * (y1 - y0));
    }
  return out;
}
}  // namespace

Image<std::uint8_t> static_mask_from_pair(const Image<float>& a, const Image<float>& b, const AutoMaskOptions& opt) {
  opt.validate();
  if (a.width() != b.width() || a.height() != b.height())
    throw Error("static mask: the two images differ in size");
  const int w = a.width(), h = a.height();
  Image<double> diff(w, h), va(w, h), va2(w, h);
  std::vector<float> absd(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = std::abs(static_cast<double>(a.data()[i]) - b.data()[i]);
    diff.data()[i] = d;
    absd[i] = static_cast<float>(d);
    va.data()[i] = a.data()[i];
    va2.data()[i] = static_cast<double>(a.data()[i]) * a.data()[i];
  }
  // Noise s.d. of A - B: lower quartile of |A - B| / 0.3186 (Gaussian), robust to
  // the moving particles as long as a quarter of the pixels only see noise. At least
  // a tenth of an 8-bit grey level (quantised, noise-free frames).
  const auto q = absd.begin() + static_cast<std::ptrdiff_t>(absd.size() / 4);
  std::nth_element(absd.begin(), q, absd.end());
  const double sd_diff = std::max(static_cast<double>(*q) / 0.3186, 0.1 / 255);
  const int r = opt.pair_box_px / 2;
  const auto md = box_mean(diff, r), ma = box_mean(va, r), ma2 = box_mean(va2, r);
  // E|N(0, s)| = s sqrt(2 / pi); the s.d. of A alone is s / sqrt(2).
  const double diff_level = opt.pair_diff_factor * sd_diff * std::sqrt(2 / 3.141592653589793);
  const double texture_level = opt.pair_texture_factor * sd_diff / std::sqrt(2.0);
  Image<std::uint8_t> m(w, h, 0);
  for (std::size_t i = 0; i < m.size(); ++i) {
    const double var = std::max(0.0, ma2.data()[i] - ma.data()[i] * ma.data()[i]);
    m.data()[i] = (md.data()[i] < diff_level && std::sqrt(var) > texture_level) ? 1 : 0;
  }
  return m;
}

void compose_mask(Image<std::uint8_t>& out, int width, int height, const Image<std::uint8_t>* statics,
                  const Walls* walls, double base_row_px, const Image<std::uint8_t>* user, const AutoMaskOptions& opt) {
  out.resize(width, height);
  out.fill(0);
  const auto check = [&](const Image<std::uint8_t>* m, const char* what) {
    if (m && !m->empty() && (m->width() != width || m->height() != height))
      throw Error(std::string(what) + " mask is " + std::to_string(m->width()) + "x" + std::to_string(m->height()) +
                  " px but the frames are " + std::to_string(width) + "x" + std::to_string(height) + " px");
  };
  check(statics, "the static");
  check(user, "the user");
  const int base_row = (opt.base && std::isfinite(base_row_px))
                           ? std::clamp(static_cast<int>(std::floor(base_row_px)) - opt.margin_px, 0, height)
                           : height;
  int left = 0, right = width;
  if (opt.walls && walls) {
    if (walls->left_found) left = std::clamp(walls->left_px + opt.margin_px, 0, width);
    if (walls->right_found) right = std::clamp(walls->right_px - opt.margin_px, 0, width);
  }
  for (int y = 0; y < height; ++y) {
    std::uint8_t* o = out.row(y);
    const std::uint8_t* s = (opt.statics && statics && !statics->empty()) ? statics->row(y) : nullptr;
    const std::uint8_t* u = (user && !user->empty()) ? user->row(y) : nullptr;
    for (int x = 0; x < width; ++x) {
      const bool m = y >= base_row || x < left || x >= right || (s && s[x]) || (u && u[x]);
      o[x] = m ? 255 : 0;
    }
  }
}

}  // namespace shakelab::vision
