#include "shakelab/piv/evaluate.hpp"

namespace shakelab::piv {

void sample_field(const VectorField& f, double x, double y, double& u, double& v) {
  int ix, iy;
  double tx, ty;
  grid_position(f.x_px, x, ix, tx);
  grid_position(f.y_px, y, iy, ty);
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
