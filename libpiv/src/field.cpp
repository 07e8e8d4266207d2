#include "shakelab/piv/field.hpp"

#include <algorithm>
#include <cmath>

#include "shakelab/vision/error.hpp"

namespace shakelab::piv {

const char* to_string(Flag f) {
  switch (f) {
    case Flag::kValid: return "valid";
    case Flag::kReplaced: return "replaced";
    case Flag::kInvalid: return "invalid";
    case Flag::kMasked: return "masked";
  }
  return "?";
}

void VectorField::resize(int nx_, int ny_) {
  nx = nx_;
  ny = ny_;
  const std::size_t n = size();
  u.assign(n, 0.0f);
  v.assign(n, 0.0f);
  peak_ratio.assign(n, 0.0f);
  correlation.assign(n, 0.0f);
  flag.assign(n, Flag::kValid);
}

void grid_position(const std::vector<double>& c, double p, int& i0, double& t) {
  const int n = static_cast<int>(c.size());
  if (n < 2) {
    i0 = 0;
    t = 0;
    return;
  }
  const double g = std::clamp((p - c[0]) / (c[1] - c[0]), 0.0, static_cast<double>(n - 1));
  i0 = std::min(static_cast<int>(g), n - 2);
  t = g - i0;
}

std::size_t VectorField::count(Flag f) const {
  return static_cast<std::size_t>(std::count(flag.begin(), flag.end(), f));
}

void ValidationOptions::validate() const {
  const auto bad = [](const std::string& field, double v, const std::string& rule) {
    throw Error("validation option " + field + " = " + std::to_string(v) + ": " + rule);
  };
  if (!(median_eps_px >= 0)) bad("median_eps_px", median_eps_px, "expected >= 0 px");
  if (!(median_threshold > 0)) bad("median_threshold", median_threshold, "expected > 0");
  if (!(min_peak_ratio >= 0)) bad("min_peak_ratio", min_peak_ratio, "expected >= 0 (0 = off)");
  if (!(min_correlation >= 0 && min_correlation < 1))
    bad("min_correlation", min_correlation, "expected in [0, 1)");
  if (!(max_displacement_px >= 0)) bad("max_displacement_px", max_displacement_px, "expected >= 0 (0 = off)");
}

namespace {
double median(std::vector<double>& v) {
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  double hi = v[m];
  if (v.size() % 2 == 1) return hi;
  const double lo = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m));
  return 0.5 * (lo + hi);
}
}  // namespace

std::size_t detect_outliers(VectorField& f, const ValidationOptions& opt) {
  std::size_t rejected = 0;
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (f.flag[i] == Flag::kMasked || f.flag[i] == Flag::kInvalid) continue;
    bool bad = false;
    if (opt.min_peak_ratio > 0 && f.peak_ratio[i] < opt.min_peak_ratio) bad = true;
    if (opt.min_correlation > 0 && f.correlation[i] < opt.min_correlation) bad = true;
    if (opt.max_displacement_px > 0 &&
        (std::abs(f.u[i]) > opt.max_displacement_px || std::abs(f.v[i]) > opt.max_displacement_px))
      bad = true;
    if (!std::isfinite(f.u[i]) || !std::isfinite(f.v[i])) bad = true;
    if (bad) {
      f.flag[i] = Flag::kInvalid;
      f.u[i] = f.v[i] = 0;
      ++rejected;
    }
  }
  if (!opt.median_test) return rejected;
  // Normalised median test against the vectors that passed the tests above; all
  // decisions use the field as it was before this sweep.
  std::vector<Flag> out = f.flag;
  std::vector<double> nu, nv, ru, rv;
  for (int iy = 0; iy < f.ny; ++iy)
    for (int ix = 0; ix < f.nx; ++ix) {
      const std::size_t i = f.at(ix, iy);
      if (f.flag[i] != Flag::kValid && f.flag[i] != Flag::kReplaced) continue;
      nu.clear();
      nv.clear();
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          if (!dx && !dy) continue;
          const int jx = ix + dx, jy = iy + dy;
          if (jx < 0 || jy < 0 || jx >= f.nx || jy >= f.ny) continue;
          const std::size_t j = f.at(jx, jy);
          if (f.flag[j] != Flag::kValid && f.flag[j] != Flag::kReplaced) continue;
          nu.push_back(f.u[j]);
          nv.push_back(f.v[j]);
        }
      if (nu.size() < 2) continue;  // isolated: nothing to compare with
      ru = nu;
      rv = nv;
      const double mu = median(ru), mv = median(rv);
      for (std::size_t k = 0; k < nu.size(); ++k) {
        ru[k] = std::abs(nu[k] - mu);
        rv[k] = std::abs(nv[k] - mv);
      }
      const double rmu = median(ru), rmv = median(rv);
      const double r0u = std::abs(f.u[i] - mu) / (rmu + opt.median_eps_px);
      const double r0v = std::abs(f.v[i] - mv) / (rmv + opt.median_eps_px);
      if (r0u > opt.median_threshold || r0v > opt.median_threshold) {
        out[i] = Flag::kInvalid;
        ++rejected;
      }
    }
  for (std::size_t i = 0; i < f.size(); ++i)
    if (out[i] == Flag::kInvalid && f.flag[i] != Flag::kInvalid) {
      f.flag[i] = Flag::kInvalid;
      f.u[i] = f.v[i] = 0;
    }
  return rejected;
}

void replace_outliers(VectorField& f, const ValidationOptions&) {
  std::vector<double> nu, nv;
  {
    std::vector<Flag> flags = f.flag;
    std::vector<float> u = f.u, v = f.v;
    for (int iy = 0; iy < f.ny; ++iy)
      for (int ix = 0; ix < f.nx; ++ix) {
        const std::size_t i = f.at(ix, iy);
        if (f.flag[i] != Flag::kInvalid) continue;
        nu.clear();
        nv.clear();
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int jx = ix + dx, jy = iy + dy;
            if ((!dx && !dy) || jx < 0 || jy < 0 || jx >= f.nx || jy >= f.ny) continue;
            const std::size_t j = f.at(jx, jy);
            if (f.flag[j] != Flag::kValid) continue;
            nu.push_back(f.u[j]);
            nv.push_back(f.v[j]);
          }
        if (nu.empty()) continue;
        u[i] = static_cast<float>(median(nu));
        v[i] = static_cast<float>(median(nv));
        flags[i] = Flag::kReplaced;
      }
    f.flag = std::move(flags);
    f.u = std::move(u);
    f.v = std::move(v);
  }
}

namespace {
bool usable(const VectorField& f, int ix, int iy) {
  const Flag g = f.flag[f.at(ix, iy)];
  return g == Flag::kValid || g == Flag::kReplaced;
}
// d(component)/dx or /dy by central differences, one-sided at edges; false when a
// needed neighbour is not usable.
bool derivative(const VectorField& f, const std::vector<float>& c, int ix, int iy, bool along_x,
                double& out) {
  const int n = along_x ? f.nx : f.ny;
  const int i = along_x ? ix : iy;
  if (n < 2) return false;
  int lo = std::max(0, i - 1), hi = std::min(n - 1, i + 1);
  const auto idx = [&](int k) { return along_x ? f.at(k, iy) : f.at(ix, k); };
  const auto ok = [&](int k) { return along_x ? usable(f, k, iy) : usable(f, ix, k); };
  if (!ok(lo)) lo = i;
  if (!ok(hi)) hi = i;
  if (lo == hi || !ok(i)) return false;
  const double h = along_x ? f.x_px[hi] - f.x_px[lo] : f.y_px[hi] - f.y_px[lo];
  out = (c[idx(hi)] - c[idx(lo)]) / h;
  return true;
}

// A combination of two first derivatives at every node, 0 where one is missing:
// first = d(c1)/d(x1), second = d(c2)/d(x2).
std::vector<float> combine_derivatives(const VectorField& f, const std::vector<float>& c1, bool x1,
                                       const std::vector<float>& c2, bool x2, double sign2) {
  std::vector<float> out(f.size(), 0.0f);
  for (int iy = 0; iy < f.ny; ++iy)
    for (int ix = 0; ix < f.nx; ++ix) {
      double d1, d2;
      if (derivative(f, c1, ix, iy, x1, d1) && derivative(f, c2, ix, iy, x2, d2))
        out[f.at(ix, iy)] = static_cast<float>(d1 + sign2 * d2);
    }
  return out;
}
}  // namespace

std::vector<float> vorticity(const VectorField& f) { return combine_derivatives(f, f.v, true, f.u, false, -1.0); }

std::vector<float> divergence(const VectorField& f) { return combine_derivatives(f, f.u, true, f.v, false, +1.0); }

std::vector<float> speed(const VectorField& f) {
  std::vector<float> s(f.size());
  for (std::size_t i = 0; i < f.size(); ++i) s[i] = std::hypot(f.u[i], f.v[i]);
  return s;
}

}  // namespace shakelab::piv
