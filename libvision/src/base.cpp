#include "shakelab/vision/base.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>

#include "shakelab/vision/error.hpp"

namespace shakelab::vision {

void BaseOptions::validate() const {
  const auto bad = [](const std::string& field, double v, const std::string& rule) {
    throw Error("base option " + field + " = " + std::to_string(v) + ": " + rule);
  };
  if (min_plate_rows < 4) bad("min_plate_rows", min_plate_rows, "expected >= 4 rows");
  if (!(max_flat_texture > 0 && max_flat_texture < 1)) bad("max_flat_texture", max_flat_texture, "expected in (0, 1)");
  if (!(min_contrast_fraction > 0 && min_contrast_fraction <= 1))
    bad("min_contrast_fraction", min_contrast_fraction, "expected in (0, 1]");
  if (!(min_texture_above >= 0 && min_texture_above < 1))
    bad("min_texture_above", min_texture_above, "expected in [0, 1)");
  if (!(max_step_px >= 0)) bad("max_step_px", max_step_px, "expected >= 0 (0 = off)");
}

namespace {

// Noise threshold for a horizontal step between neighbours, from the lower
// quartile of |I(x+1) - I(x)| over columns [x0, x1): for Gaussian noise of s.d.
// sigma the difference has s.d. sqrt(2) sigma and its absolute value's lower
// quartile is 0.3186 of that; the quartile (not the median) keeps a dense field of
// particle edges from inflating the estimate. Threshold = 5 s.d. of the difference
// (false steps ~1e-6 per pixel), at least 0.01 of full scale (2.5 grey levels at 8
// bits) for noise-free, quantised frames.
double step_threshold(ImageView<float> img, int x0, int x1) {
  std::vector<float> d;
  d.reserve(static_cast<std::size_t>(img.height()) * static_cast<std::size_t>(std::max(0, x1 - x0 - 1)));
  for (int y = 0; y < img.height(); ++y) {
    const float* r = img.row(y);
    for (int x = x0; x + 1 < x1; ++x) d.push_back(std::abs(r[x + 1] - r[x]));
  }
  if (d.empty()) return 0.01;
  const auto q = d.begin() + static_cast<std::ptrdiff_t>(d.size() / 4);
  std::nth_element(d.begin(), q, d.end());
  const double sd_diff = *q / 0.3186;
  return std::max(5.0 * sd_diff, 0.01);
}

double median_of(std::vector<double>& v) {
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  if (v.size() % 2 == 1) return v[m];
  const double lo = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m));
  return 0.5 * (lo + v[m]);
}

}  // namespace

Walls detect_walls(ImageView<float> img) {
  Walls w;
  const int width = img.width(), height = img.height();
  w.left_px = 0;
  w.right_px = width;
  if (width < 8 || height < 8) return w;
  const double thr = step_threshold(img, 0, width);
  // Per column boundary b (between b - 1 and b): rows with a step of each sign.
  std::vector<int> pos(static_cast<std::size_t>(width), 0), neg(static_cast<std::size_t>(width), 0);
  for (int y = 0; y < height; ++y) {
    const float* r = img.row(y);
    for (int b = 1; b < width; ++b) {
      const float s = r[b] - r[b - 1];
      if (s > thr) ++pos[static_cast<std::size_t>(b)];
      if (s < -thr) ++neg[static_cast<std::size_t>(b)];
    }
  }
  // A wall face steps over more than half the rows with one sign. (Particles
  // touching the wall flip the sign in the rows of a dense bed, so not "all rows".)
  const auto strong = [&](int b) {
    return std::max(pos[static_cast<std::size_t>(b)], neg[static_cast<std::size_t>(b)]) > height / 2;
  };
  for (int b = 1; b < width / 2; ++b)
    if (strong(b)) w.left_found = true, w.left_px = b;
  for (int b = width - 1; b > width / 2; --b)
    if (strong(b)) w.right_found = true, w.right_px = b;
  return w;
}

BaseRow detect_base(ImageView<float> img, const Walls& walls, const BaseOptions& opt, double previous_row_px) {
  opt.validate();
  BaseRow out;
  const int height = img.height();
  // Two columns clear of each wall face (its anti-aliased column and a margin).
  const int x0 = std::max(0, walls.left_px + (walls.left_found ? 2 : 0));
  const int x1 = std::min(img.width(), walls.right_px - (walls.right_found ? 2 : 0));
  const int ncols = x1 - x0;
  if (ncols < 16) {
    out.reason = "only " + std::to_string(std::max(0, ncols)) + " columns between the side walls (need 16)";
    return out;
  }
  const double thr = step_threshold(img, x0, x1);
  std::vector<double> texture(static_cast<std::size_t>(height)), level(static_cast<std::size_t>(height));
  std::vector<double> tmp;
  for (int y = 0; y < height; ++y) {
    const float* r = img.row(y);
    int n = 0;
    for (int x = x0; x + 1 < x1; ++x) n += std::abs(r[x + 1] - r[x]) > thr;
    texture[static_cast<std::size_t>(y)] = static_cast<double>(n) / (ncols - 1);
    tmp.assign(r + x0, r + x1);
    level[static_cast<std::size_t>(y)] = median_of(tmp);
  }
  // Runs of flat rows of one level (a level jump splits a run, so a flat empty
  // region above the plate is not merged with it).
  struct Candidate {
    int top;
    double score, contrast;
  };
  std::vector<Candidate> cands;
  const auto flat = [&](int y) { return texture[static_cast<std::size_t>(y)] < opt.max_flat_texture; };
  for (int y = 0; y < height;) {
    if (!flat(y)) {
      ++y;
      continue;
    }
    int e = y + 1;
    while (e < height && flat(e) &&
           std::abs(level[static_cast<std::size_t>(e)] - level[static_cast<std::size_t>(e - 1)]) < 0.5 * thr)
      ++e;
    const int top = y;
    y = e;
    if (e - top < opt.min_plate_rows || top < 5) continue;
    if (opt.max_step_px > 0 && std::isfinite(previous_row_px) && std::abs(top - previous_row_px) > opt.max_step_px + 2)
      continue;
    int differ = 0;
    for (int x = x0; x < x1; ++x) {
      const double p = (img(x, top + 1) + img(x, top + 2) + img(x, top + 3)) / 3.0;
      differ += std::abs(p - img(x, top - 3)) > thr;
    }
    const double contrast = static_cast<double>(differ) / ncols;
    if (contrast < opt.min_contrast_fraction) continue;
    double above = 0;
    int rows = 0;
    for (int k = std::max(0, top - 10); k < top - 2; ++k, ++rows) above += texture[static_cast<std::size_t>(k)];
    const double texture_above = rows ? above / rows : 0.0;
    if (texture_above < opt.min_texture_above) continue;  // the lid's or the plate's underside
    const double score = contrast + texture_above;
    cands.push_back({top, score, contrast});
  }
  if (cands.empty()) {
    out.reason = "no flat horizontal band of >= " + std::to_string(opt.min_plate_rows) +
                 " rows that differs from the rows above it in >= " +
                 std::to_string(static_cast<int>(std::lround(100 * opt.min_contrast_fraction))) +
                 " % of the columns and has granular material (texture) above it (no base plate in view?)";
    return out;
  }
  // The best score wins; near-ties (0.02) go to the lowest candidate (see base.hpp).
  double best_score = 0;
  for (const auto& c : cands) best_score = std::max(best_score, c.score);
  Candidate best{0, 0, 0};
  for (const auto& c : cands)
    if (c.score >= best_score - 0.02) best = c;
  // Sub-pixel: plate coverage of rows top-2 .. top+1 per column (see base.hpp).
  const int top = best.top;
  std::vector<double> rows_px, contrasts;
  for (int x = x0; x < x1; ++x) {
    const double a3 = img(x, top - 3), a4 = img(x, top - 4);
    if (std::abs(a3 - a4) >= thr) continue;  // an edge just above: A unknown
    const double a = 0.5 * (a3 + a4);
    const double p = (img(x, top + 1) + img(x, top + 2) + img(x, top + 3)) / 3.0;
    if (std::abs(p - a) < 2 * thr) continue;  // coverage ill-conditioned
    double sum = 0, prev = -1;
    bool clean = true;
    for (int k = top - 2; k <= top + 1; ++k) {
      const double c = (img(x, k) - a) / (p - a);
      // A clean step: coverage within [0, 1] and non-decreasing downward, to noise.
      if (c < -0.25 || c > 1.25 || c < prev - 0.25) {
        clean = false;
        break;
      }
      prev = c;
      sum += c;
    }
    if (!clean) continue;
    rows_px.push_back(top + 2 - sum);
    contrasts.push_back(std::abs(p - a));
  }
  const int need = std::max(8, ncols / 50);
  if (static_cast<int>(rows_px.size()) < need) {
    out.reason = "a plate edge near row " + std::to_string(top) + " but only " + std::to_string(rows_px.size()) +
                 " columns show a clean step (need " + std::to_string(need) + ")";
    return out;
  }
  out.found = true;
  out.contrast_fraction = best.contrast;
  out.columns_used = static_cast<int>(rows_px.size());
  out.row_px = median_of(rows_px);
  out.contrast = median_of(contrasts);
  return out;
}

double drive_gamma(double amplitude_m, double frequency_hz, double gravity_m_s2) {
  const double w = 2 * std::numbers::pi * frequency_hz;
  return amplitude_m * w * w / gravity_m_s2;
}

SineFit fit_sine(const std::vector<double>& time_s, const std::vector<double>& row_px, double f_guess_hz) {
  SineFit out;
  std::vector<double> t, r;
  for (std::size_t i = 0; i < std::min(time_s.size(), row_px.size()); ++i)
    if (std::isfinite(row_px[i]) && std::isfinite(time_s[i])) t.push_back(time_s[i]), r.push_back(row_px[i]);
  const std::size_t n = t.size();
  if (n < 8) {
    out.reason = "only " + std::to_string(n) + " frames with a base row (need 8)";
    return out;
  }
  const double t_lo = *std::min_element(t.begin(), t.end()), t_hi = *std::max_element(t.begin(), t.end());
  const double span = t_hi - t_lo;
  if (!(span > 0)) {
    out.reason = "all frames have the same time stamp (no frame rate?)";
    return out;
  }
  // Centred time, for conditioning; the phase is moved back to t = 0 at the end.
  const double t0 = 0.5 * (t_lo + t_hi);
  double mean = 0;
  for (double v : r) mean += v;
  mean /= static_cast<double>(n);
  double f = f_guess_hz;
  if (!(f > 0)) {
    // Periodogram on a grid of 1/(4 span) up to the Nyquist rate of the mean spacing,
    // then the peak polished by a parabola through its neighbours.
    const double nyquist = 0.5 * (static_cast<double>(n) - 1) / span;
    const double df = 0.25 / span;
    const int g = std::max(4, static_cast<int>(nyquist / df));
    std::vector<double> power(static_cast<std::size_t>(g + 1), 0.0);
    for (int k = 1; k <= g; ++k) {
      const double w = 2 * std::numbers::pi * k * df;
      std::complex<double> s{0, 0};
      for (std::size_t i = 0; i < n; ++i) s += (r[i] - mean) * std::polar(1.0, -w * (t[i] - t0));
      power[static_cast<std::size_t>(k)] = std::norm(s);
    }
    int kb = 1;
    for (int k = 2; k <= g; ++k)
      if (power[static_cast<std::size_t>(k)] > power[static_cast<std::size_t>(kb)]) kb = k;
    double shift = 0;
    if (kb > 1 && kb < g) {
      const double pm = power[static_cast<std::size_t>(kb - 1)], p0 = power[static_cast<std::size_t>(kb)],
                   pp = power[static_cast<std::size_t>(kb + 1)];
      const double den = pm - 2 * p0 + pp;
      if (den < 0) shift = 0.5 * (pm - pp) / den;
    }
    f = (kb + shift) * df;
  }
  // Gauss-Newton on a sin(w tc) + b cos(w tc) + c with w = 2 pi f.
  const auto solve_linear = [&](double fq, Eigen::Vector3d& abc) {
    Eigen::MatrixXd m(static_cast<Eigen::Index>(n), 3);
    Eigen::VectorXd y(static_cast<Eigen::Index>(n));
    const double w = 2 * std::numbers::pi * fq;
    for (std::size_t i = 0; i < n; ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      m(ii, 0) = std::sin(w * (t[i] - t0));
      m(ii, 1) = std::cos(w * (t[i] - t0));
      m(ii, 2) = 1;
      y(ii) = r[i];
    }
    abc = m.colPivHouseholderQr().solve(y);
    return (m * abc - y).squaredNorm();
  };
  Eigen::Vector3d abc;
  double sse = solve_linear(f, abc);
  for (int it = 0; it < 50; ++it) {
    Eigen::MatrixXd jac(static_cast<Eigen::Index>(n), 4);
    Eigen::VectorXd res(static_cast<Eigen::Index>(n));
    const double w = 2 * std::numbers::pi * f;
    for (std::size_t i = 0; i < n; ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      const double tc = t[i] - t0, s = std::sin(w * tc), c = std::cos(w * tc);
      jac(ii, 0) = s;
      jac(ii, 1) = c;
      jac(ii, 2) = 1;
      jac(ii, 3) = 2 * std::numbers::pi * tc * (abc(0) * c - abc(1) * s);
      res(ii) = r[i] - (abc(0) * s + abc(1) * c + abc(2));
    }
    const Eigen::Vector4d step = jac.colPivHouseholderQr().solve(res);
    // Damped: halve the frequency step until the error does not grow.
    double lambda = 1;
    bool improved = false;
    for (int h = 0; h < 20; ++h, lambda *= 0.5) {
      const double fq = f + lambda * step(3);
      if (!(fq > 0)) continue;
      Eigen::Vector3d trial;
      const double e = solve_linear(fq, trial);
      if (e <= sse) {
        improved = std::abs(lambda * step(3)) > 1e-12 * std::max(1.0, f);
        f = fq;
        abc = trial;
        sse = e;
        break;
      }
    }
    if (!improved) break;
  }
  out.ok = true;
  out.frequency_hz = f;
  out.amplitude_px = std::hypot(abc(0), abc(1));
  out.offset_px = abc(2);
  double phase = std::atan2(abc(1), abc(0)) - 2 * std::numbers::pi * f * t0;
  phase = std::remainder(phase, 2 * std::numbers::pi);
  if (phase <= -std::numbers::pi) phase += 2 * std::numbers::pi;
  out.phase_rad = phase;
  out.residual_px = std::sqrt(sse / static_cast<double>(n));
  return out;
}

}  // namespace shakelab::vision
