#pragma once
// Error statistics of a measured field against the truth.
#include <algorithm>
#include <cmath>
#include "shakelab/piv/field.hpp"
#include "shakelab/piv/synthetic_flow.hpp"

namespace shakelab::piv {

struct ErrorStats {
  std::size_t compared = 0;     // vectors inside the evaluation region, not masked
  std::size_t valid = 0;        // of those, flagged valid (not replaced/invalid)
  double bias_u = 0, bias_v = 0;  // mean error per component, px
  double rms_u = 0, rms_v = 0;    // RMS error per component (including bias), px
  double rms = 0;               // RMS of the error vector magnitude, px
  double max_error = 0;         // largest error magnitude, px
  double fraction_bad = 0;      // fraction with error magnitude > 0.5 px
};

// Compares every non-masked vector (invalid ones count as measured 0, replaced ones
// with their replacement) whose window centre lies at least border_px from every
// image edge. `truth(x, y, u, v)` gives the exact displacement.
template <class Truth>
ErrorStats compare_field(const VectorField& f, int width, int height, double border_px,
                         Truth truth);

// Convenience for synthetic flows.
ErrorStats compare_to_flow(const VectorField& f, const FlowOptions& flow, int width, int height,
                           double border_px);
// Against a truth field on a grid (bilinear interpolation).
ErrorStats compare_to_field(const VectorField& f, const VectorField& truth, int width, int height,
                            double border_px);
// Bilinear interpolation of a field's u, v at (x, y) (clamped to the grid).
void sample_field(const VectorField& f, double x, double y, double& u, double& v);

template <class Truth>
ErrorStats compare_field(const VectorField& f, int width, int height, double border_px,
                         Truth truth) {
  ErrorStats s;
  double su = 0, sv = 0, suu = 0, svv = 0;
  std::size_t bad = 0;
  for (int iy = 0; iy < f.ny; ++iy)
    for (int ix = 0; ix < f.nx; ++ix) {
      const double x = f.x_px[ix], y = f.y_px[iy];
      if (x < border_px || y < border_px || x > width - border_px || y > height - border_px)
        continue;
      const std::size_t i = f.at(ix, iy);
      if (f.flag[i] == Flag::kMasked) continue;
      double tu, tv;
      truth(x, y, tu, tv);
      const double eu = f.u[i] - tu, ev = f.v[i] - tv;
      ++s.compared;
      if (f.flag[i] == Flag::kValid) ++s.valid;
      su += eu;
      sv += ev;
      suu += eu * eu;
      svv += ev * ev;
      const double e = std::sqrt(eu * eu + ev * ev);
      s.max_error = std::max(s.max_error, e);
      if (e > 0.5) ++bad;
    }
  if (s.compared == 0) return s;
  const double n = static_cast<double>(s.compared);
  s.bias_u = su / n;
  s.bias_v = sv / n;
  s.rms_u = std::sqrt(suu / n);
  s.rms_v = std::sqrt(svv / n);
  s.rms = std::sqrt((suu + svv) / n);
  s.fraction_bad = static_cast<double>(bad) / n;
  return s;
}

}  // namespace shakelab::piv
