#include "shakelab/piv/evaluate.hpp"

namespace shakelab::piv {

void sample_field(const VectorField& f, double x, double y, double& u, double& v) {
  const auto coord = [](const std::vector<double>& c, double p, int& i0, double& t) {
    const int n = static_cast<int>(c.size());
    if (n == 1) {
      i0 = 0;
      t = 0;
      return;
    }
    const double g = std::clamp((p - c[0]) / (c[1] - c[0]), 0.0, static_cast<double>(n - 1));
    i0 = std::min(static_cast<int>(g), n - 2);
    t = g - i0;
  };
  int ix, iy;
  double tx, ty;
  coord(f.x_px, x, ix, tx);
  coord(f.y_px, y, iy, ty);
  const int ix1 = std::min(ix + 1, f.nx - 1), iy1 = std::min(iy + 1, f.ny - 1);
  const auto bil = [&](const std::vector<float>& c) {
    return (1 - ty) * ((1 - tx) * c[f.at(ix, iy)] + tx * c[f.at(ix1, iy)]) +
           ty * ((1 - tx) * c[f.at(ix, iy1)] + tx * c[f.at(ix1, iy1)]);
  };
  u = bil(f.u);
  v = bil(f.v);
}

ErrorStats compare_to_flow(const VectorField& f, const FlowOptions& flow, int width, int height, double border_px) {
  return compare_field(f, width, height, border_px,
                       [&](double x, double y, double& u, double& v) { displacement(flow, width, height, x, y, u, v); });
}

ErrorStats compare_to_field(const VectorField& f, const VectorField& truth, int width, int height, double border_px) {
  return compare_field(f, width, height, border_px,
                       [&](double x, double y, double& u, double& v) { sample_field(truth, x, y, u, v); });
}

}  // namespace shakelab::piv
