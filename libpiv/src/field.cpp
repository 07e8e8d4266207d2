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
