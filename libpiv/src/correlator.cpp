#include "shakelab/piv/correlator.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#endif

#include "shakelab/vision/error.hpp"

namespace shakelab::piv {
void DirectCorrelator::correlate(const float* a, const float* b, float* plane) {
  const int n = n_;
  for (int dy = 0; dy < n; ++dy)
    for (int dx = 0; dx < n; ++dx) {
      double s = 0;
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x)
          s += static_cast<double>(a[y * n + x]) * b[((y + dy) % n) * n + (x + dx) % n];
      plane[dy * n + dx] = static_cast<float>(s);
    }
}

FftPlans::FftPlans(int n) : n_(n) {
  SHAKELAB_ASSERT(n >= 2);
  const std::size_t nc = static_cast<std::size_t>(n) * (n / 2 + 1);
  // FFTW_ESTIMATE, not FFTW_MEASURE (issue 14): MEASURE times candidate algorithms,
  // so two runs of the same command could pick different plans and give results
  // differing in the last bits (measured: 3 259 of 3 969 vectors of a 512^2 pair
  // differed between two identical runs); and planning the 64, 32 and 16 px sizes
  // took 0.25-0.4 s of a one-pair run. The estimated plans execute within 0-5 % of
  // the measured ones for these sizes (docs/benchmarks.md). The buffers are only
  // for the planner; the plans are used with the new-array execute functions on each
  // correlator's own buffers (same fftwf_malloc alignment).
  core::RealBuffer r(static_cast<std::size_t>(n) * n);
  core::ComplexBuffer c(nc);
  try {
    forward_ = core::FftwPlan::r2c_2d(n, n, r.data(), c.data(), FFTW_ESTIMATE);
    inverse_ = core::FftwPlan::c2r_2d(n, n, c.data(), r.data(), FFTW_ESTIMATE);
  } catch (const Error&) {
    throw Error("FFTW could not make a plan for " + std::to_string(n) + " px windows");
  }
}

FftPlans::~FftPlans() = default;

FftCorrelator::FftCorrelator(std::shared_ptr<const FftPlans> plans) : plans_(std::move(plans)) {
  const int n = plans_->size();
  const std::size_t nc = static_cast<std::size_t>(n) * (n / 2 + 1);
  // fftwf_alloc_* gives the SIMD alignment the plans were made with.
  real_ = fftwf_alloc_real(static_cast<std::size_t>(n) * n);
  real_b_ = fftwf_alloc_real(static_cast<std::size_t>(n) * n);
  fa_ = fftwf_alloc_complex(nc);
  fb_ = fftwf_alloc_complex(nc);
}

FftCorrelator::~FftCorrelator() {
  fftwf_free(real_);
  fftwf_free(real_b_);
  fftwf_free(fa_);
  fftwf_free(fb_);
}

void FftCorrelator::correlate(const float* a, const float* b, float* plane) {
  const int n = plans_->size();
  const std::size_t nn = static_cast<std::size_t>(n) * n;
  const std::size_t nc = static_cast<std::size_t>(n) * (n / 2 + 1);
  std::memcpy(real_, a, nn * sizeof(float));  // r2c may overwrite its input
  fftwf_execute_dft_r2c(plans_->forward(), real_, fa_);
  std::memcpy(real_, b, nn * sizeof(float));
  fftwf_execute_dft_r2c(plans_->forward(), real_, fb_);
  // R = IFFT(conj(A) B): sum_x a(x) b(x + d). Scale 1/n^2 for FFTW's unnormalised inverse.
  const float scale = 1.0f / static_cast<float>(nn);
  for (std::size_t k = 0; k < nc; ++k) {
    const float ar = fa_[k][0], ai = -fa_[k][1], br = fb_[k][0], bi = fb_[k][1];
    fa_[k][0] = (ar * br - ai * bi) * scale;
    fa_[k][1] = (ar * bi + ai * br) * scale;
  }
  fftwf_execute_dft_c2r(plans_->inverse(), fa_, real_);
  std::memcpy(plane, real_, nn * sizeof(float));
}

namespace {
// spec_a[k] = conj(spec_a[k]) spec_b[k] * scale for k in [begin, nc), scalar.
void product_scalar(fftwf_complex* fa, const fftwf_complex* fb, std::size_t begin, std::size_t nc, float scale) {
  for (std::size_t k = begin; k < nc; ++k) {
    const float ar = fa[k][0], ai = -fa[k][1], br = fb[k][0], bi = fb[k][1];
    fa[k][0] = (ar * br - ai * bi) * scale;
    fa[k][1] = (ar * bi + ai * br) * scale;
  }
}

#if defined(__GNUC__) && defined(__x86_64__)
#define SHAKELAB_PIV_PRODUCT_AVX2 1
// The same, four complex values per step with AVX2 + FMA (chosen at run time; the
// build targets baseline x86-64). Differs from the scalar loop in the last bits
// (fused multiply-adds), the same for every window and thread count.
__attribute__((target("avx2,fma"))) std::size_t product_avx2(fftwf_complex* fa, const fftwf_complex* fb, std::size_t nc,
                                                            float scale) {
  float* a = &fa[0][0];
  const float* b = &fb[0][0];
  const __m256 s = _mm256_set1_ps(scale);
  std::size_t k = 0;
  for (; k + 4 <= nc; k += 4) {
    const __m256 va = _mm256_loadu_ps(a + 2 * k), vb = _mm256_loadu_ps(b + 2 * k);
    // conj(a) b: re = ar br + ai bi, im = ar bi - ai br.
    const __m256 t1 = _mm256_mul_ps(va, _mm256_moveldup_ps(vb));                     // ar br, ai br
    const __m256 r = _mm256_fmsubadd_ps(_mm256_permute_ps(va, 0xB1), _mm256_movehdup_ps(vb), t1);  // ai bi + ar br, ar bi - ai br
    _mm256_storeu_ps(a + 2 * k, _mm256_mul_ps(r, s));
  }
  return k;
}

bool product_has_avx2() {
  static const bool yes = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return yes;
}
#endif
}  // namespace

void FftCorrelator::correlate_inputs() {
  const int n = plans_->size();
  const std::size_t nc = static_cast<std::size_t>(n) * (n / 2 + 1);
  fftwf_execute_dft_r2c(plans_->forward(), real_, fa_);
  fftwf_execute_dft_r2c(plans_->forward(), real_b_, fb_);
  // As in correlate(), with the DC bin zeroed: the correlation of the windows with
  // their means removed.
  const float scale = 1.0f / static_cast<float>(static_cast<std::size_t>(n) * n);
  std::size_t k = 0;
#ifdef SHAKELAB_PIV_PRODUCT_AVX2
  if (product_has_avx2()) k = product_avx2(fa_, fb_, nc, scale);
#endif
  product_scalar(fa_, fb_, k, nc, scale);
  fa_[0][0] = fa_[0][1] = 0.0f;
  fftwf_execute_dft_c2r(plans_->inverse(), fa_, real_);
}

const char* to_string(SubpixelMethod m) {
  switch (m) {
    case SubpixelMethod::kGauss3: return "gauss3";
    case SubpixelMethod::kGauss2d: return "gauss2d";
    case SubpixelMethod::kParabolic: return "parabolic";
    case SubpixelMethod::kCentroid: return "centroid";
  }
  return "?";
}

SubpixelMethod parse_subpixel_method(const std::string& text, const std::string& option) {
  for (auto m : {SubpixelMethod::kGauss3, SubpixelMethod::kGauss2d, SubpixelMethod::kParabolic,
                 SubpixelMethod::kCentroid})
    if (text == to_string(m)) return m;
  throw Error(option + " '" + text + "': expected gauss3, gauss2d, parabolic or centroid");
}

namespace {
inline int wrap(int i, int n) { return ((i % n) + n) % n; }
inline int signed_shift(int i, int n) { return i <= (n - 1) / 2 ? i : i - n; }

// 3-point fits along one axis: values at -1, 0, +1.
double parabolic3(double l, double c, double r) {
  const double den = l - 2 * c + r;
  return den < 0 ? 0.5 * (l - r) / den : 0.0;
}
// 3-point Gaussian fit; ln c is given (the centre is shared by the x and y fits).
bool gauss3_lc(double l, double c, double lc, double r, double& out) {
  if (!(l > 0 && c > 0 && r > 0)) return false;
  const double ll = std::log(l), lr = std::log(r);
  const double den = ll - 2 * lc + lr;
  if (!(den < 0)) return false;
  out = 0.5 * (ll - lr) / den;
  return true;
}
}  // namespace

namespace {
// Sub-pixel offset from the 3x3 values around an integer maximum, v[j][i]: row
// offset j - 1, column offset i - 1. Shared by subpixel_offset and the scaled peak
// search, so both give the same numbers.
void offset_3x3(const double (&v)[3][3], SubpixelMethod method, double& ox, double& oy) {
  ox = oy = 0;
  const auto parab = [&] {
    ox = parabolic3(v[1][0], v[1][1], v[1][2]);
    oy = parabolic3(v[0][1], v[1][1], v[2][1]);
  };
  switch (method) {
    case SubpixelMethod::kParabolic: parab(); break;
    case SubpixelMethod::kGauss3: {
      const double lc = v[1][1] > 0 ? std::log(v[1][1]) : 0.0;
      if (!gauss3_lc(v[1][0], v[1][1], lc, v[1][2], ox) || !gauss3_lc(v[0][1], v[1][1], lc, v[2][1], oy)) parab();
      break;
    }
    case SubpixelMethod::kGauss2d: {
      // Least-squares fit ln v = a0 + a1 x + a2 y + a3 x^2 + a4 x y + a5 y^2 on the
      // 3x3 grid (orthogonal basis: x, y, xy, x^2 - 2/3, y^2 - 2/3).
      bool positive = true;
      for (auto& row : v)
        for (double q : row) positive = positive && q > 0;
      if (!positive) {
        parab();
        break;
      }
      double a1 = 0, a2 = 0, a3 = 0, a4 = 0, a5 = 0;
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) {
          const double l = std::log(v[j][i]);
          const double x = i - 1, y = j - 1;
          a1 += x * l / 6;
          a2 += y * l / 6;
          a4 += x * y * l / 4;
          a3 += (x * x - 2.0 / 3.0) * l / 2;
          a5 += (y * y - 2.0 / 3.0) * l / 2;
        }
      const double det = 4 * a3 * a5 - a4 * a4;
      if (!(a3 < 0 && a5 < 0 && det > 0)) {
        parab();
        break;
      }
      ox = (a4 * a2 - 2 * a5 * a1) / det;
      oy = (a4 * a1 - 2 * a3 * a2) / det;
      break;
    }
    case SubpixelMethod::kCentroid: {
      double s = 0, sx = 0, sy = 0;
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) {
          const double q = std::max(0.0, v[j][i]);
          s += q;
          sx += q * (i - 1);
          sy += q * (j - 1);
        }
      if (s > 0) {
        ox = sx / s;
        oy = sy / s;
      }
      break;
    }
  }
  // A sane fit stays within the 3x3 box; anything else is noise at a flat peak.
  ox = std::clamp(ox, -1.0, 1.0);
  oy = std::clamp(oy, -1.0, 1.0);
}
}  // namespace

void subpixel_offset(const float* plane, int n, int ix, int iy, SubpixelMethod method, double& ox,
                     double& oy) {
  double v[3][3];  // v[j][i]: row offset j-1, column offset i-1
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) v[j][i] = plane[wrap(iy + j - 1, n) * n + wrap(ix + i - 1, n)];
  offset_3x3(v, method, ox, oy);
}

Peak find_peak(float* plane, int n, SubpixelMethod method) {
  Peak p;
  const int nn = n * n;
  // Maximum first, then its index. Eight partial maxima make the reduction
  // vectorisable without relaxed floating-point flags.
  constexpr int kLanes = 8;
  float lane[kLanes];
  for (int l = 0; l < kLanes; ++l) lane[l] = plane[0];
  int k0 = 0;
  for (; k0 + kLanes <= nn; k0 += kLanes)
    for (int l = 0; l < kLanes; ++l) lane[l] = lane[l] > plane[k0 + l] ? lane[l] : plane[k0 + l];
  float top = plane[0];
  for (; k0 < nn; ++k0) top = std::max(top, plane[k0]);
  for (float q : lane) top = std::max(top, q);
  int best = 0;
  while (best < nn - 1 && plane[best] != top) ++best;
  if (!(top > 0) || !std::isfinite(top)) return p;
  const int ix = best % n, iy = best / n;
  // Second peak: highest value outside the 5x5 box around the first (the first
  // peak's own shoulders lie within 2 px for particle images of ~3 px). The box is
  // blanked, a plain (vectorisable) maximum taken, and the box restored.
  float saved[25];
  int box[25], nbox = 0;
  const int reach = std::min(2, (n - 1) / 2);
  for (int dy = -reach; dy <= reach; ++dy)
    for (int dx = -reach; dx <= reach; ++dx) {
      const int k = wrap(iy + dy, n) * n + wrap(ix + dx, n);
      bool dup = false;
      for (int q = 0; q < nbox; ++q) dup = dup || box[q] == k;
      if (dup) continue;
      box[nbox] = k;
      saved[nbox++] = plane[k];
    }
  for (int q = 0; q < nbox; ++q) plane[box[q]] = -std::numeric_limits<float>::infinity();
  for (int l = 0; l < kLanes; ++l) lane[l] = 0;
  int k1 = 0;
  for (; k1 + kLanes <= nn; k1 += kLanes)
    for (int l = 0; l < kLanes; ++l) lane[l] = lane[l] > plane[k1 + l] ? lane[l] : plane[k1 + l];
  float second = 0;
  for (; k1 < nn; ++k1) second = std::max(second, plane[k1]);
  for (float q : lane) second = std::max(second, q);
  for (int q = 0; q < nbox; ++q) plane[box[q]] = saved[q];
  p.found = true;
  p.height = top;
  p.peak_ratio = second > 0 ? std::min(1000.0, static_cast<double>(top) / second) : 1000.0;
  double ox, oy;
  subpixel_offset(plane, n, ix, iy, method, ox, oy);
  p.dx = signed_shift(ix, n) + ox;
  p.dy = signed_shift(iy, n) + oy;
  return p;
}

}  // namespace shakelab::piv

namespace shakelab::piv {
namespace {

// First index k in [0, nn) with plane[k] == value (nn - 1 if none), four at a
// time with SSE2 (part of baseline x86-64): the maximum's index is searched after
// the maximum, and a scalar walk over half a 64^2 plane on average cost as much as
// the maximum itself.
int find_first(const float* plane, int nn, float value) {
  int k = 0;
#if defined(__SSE2__)
  const __m128 v = _mm_set1_ps(value);
  for (; k + 4 <= nn; k += 4) {
    const int m = _mm_movemask_ps(_mm_cmpeq_ps(_mm_loadu_ps(plane + k), v));
    if (m) return k + __builtin_ctz(static_cast<unsigned>(m));
  }
#endif
  for (; k < nn - 1 && plane[k] != value; ++k) {
  }
  return std::min(k, nn - 1);
}

// Maximum of the plane (32 partial maxima: vectorisable without relaxed
// floating-point flags, and independent chains for four AVX2 or eight SSE
// registers; a maximum is the same in any grouping), starting from `init`, and the
// first index holding it. Built for AVX2 and for baseline x86-64, chosen at load
// time (GCC function multi-versioning).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
float plane_max(const float* plane, int nn, float init, int& index) {
  constexpr int kLanes = 32;
  float lane[kLanes];
  for (float& l : lane) l = init;
  int k = 0;
  for (; k + kLanes <= nn; k += kLanes)
    for (int l = 0; l < kLanes; ++l) lane[l] = lane[l] > plane[k + l] ? lane[l] : plane[k + l];
  float top = init;
  for (; k < nn; ++k) top = std::max(top, plane[k]);
  for (float q : lane) top = std::max(top, q);
  index = find_first(plane, nn, top);
  return top;
}

// The wrapped box of half-width `reach` around (cx, cy): the distinct rows and the
// distinct columns it covers (a box wider than the plane wraps onto itself; its
// cells are then the product of the distinct rows and columns, each counted once).
struct Box {
  int rows[5] = {}, cols[5] = {};
  int nr = 0, nc = 0;
  Box(int n, int cx, int cy, int reach) {
    reach = std::min(reach, 2);  // the arrays hold 5
    // Consecutive wrapped indices by increments (two divisions per box, not 20).
    int r = wrap(cy - reach, n), c = wrap(cx - reach, n);
    if (n > 2 * reach) {  // no index can repeat
      for (int d = -reach; d <= reach; ++d) {
        rows[nr++] = r;
        cols[nc++] = c;
        r = r + 1 == n ? 0 : r + 1;
        c = c + 1 == n ? 0 : c + 1;
      }
      return;
    }
    for (int d = -reach; d <= reach; ++d, r = r + 1 == n ? 0 : r + 1, c = c + 1 == n ? 0 : c + 1) {
      bool dr = false, dc = false;
      for (int q = 0; q < nr && q < 5; ++q) dr = dr || rows[q] == r;
      for (int q = 0; q < nc && q < 5; ++q) dc = dc || cols[q] == c;
      if (!dr) rows[nr++] = r;
      if (!dc) cols[nc++] = c;
    }
  }
};

// Saved plane values under blanked boxes (at most two 5x5 boxes at a time), restored
// last saved first, so that overlapping boxes give the original values back.
struct Blanked {
  int where[50];
  float saved[50];
  int count = 0;
  void blank(float* plane, int n, const Box& b, float value) {
    for (int i = 0; i < b.nr; ++i)
      for (int j = 0; j < b.nc; ++j) {
        const int k = b.rows[i] * n + b.cols[j];
        where[count] = k;
        saved[count++] = plane[k];
        plane[k] = value;
      }
  }
  void restore(float* plane) {
    while (count > 0) {
      --count;
      plane[where[count]] = saved[count];
    }
  }
};

// Maxima of the rows of a plane, kept up to date as boxes are blanked: the peak
// search takes the maximum of the plane up to four times per window (first peak,
// second peak, two candidates), and between two searches only the rows of one 5x5
// box change. Maxima are exact in any grouping (the planes hold no NaN), and the
// first index holding the maximum is in the first row whose maximum it is, so
// max_from() gives what one walk over the whole plane gives.
struct RowMaxima {
  static constexpr int kMaxRows = 256;  // larger windows use plane_max
  float m[kMaxRows];
  // Maximum of row r (of n values).
  static float row_max(const float* r, int n) {
    typedef float V4 __attribute__((vector_size(16)));
    int x = 0;
    float top = r[0];
    if (n >= 8) {
      V4 a, b;
      std::memcpy(&a, r, sizeof a);
      std::memcpy(&b, r + 4, sizeof b);
      for (x = 8; x + 8 <= n; x += 8) {
        V4 c, d;
        std::memcpy(&c, r + x, sizeof c);
        std::memcpy(&d, r + x + 4, sizeof d);
        a = a > c ? a : c;
        b = b > d ? b : d;
      }
      a = a > b ? a : b;
      top = std::max(std::max(a[0], a[1]), std::max(a[2], a[3]));
    }
    for (; x < n; ++x) top = std::max(top, r[x]);
    return top;
  }
  void all(const float* plane, int n) {
    for (int r = 0; r < n; ++r) m[r] = row_max(plane + static_cast<std::ptrdiff_t>(r) * n, n);
  }
  void rows(const float* plane, int n, const Box& b) {
    for (int i = 0; i < b.nr; ++i) m[b.rows[i]] = row_max(plane + static_cast<std::ptrdiff_t>(b.rows[i]) * n, n);
  }
  // max(init, every value) and the first index holding it (n * n - 1 when none
  // does: init above every value), as plane_max.
  float max_from(const float* plane, int n, float init, int& index) const {
    float top = init;
    for (int r = 0; r < n; ++r) top = top > m[r] ? top : m[r];
    for (int r = 0; r < n; ++r)
      if (m[r] == top) {
        const float* row = plane + static_cast<std::ptrdiff_t>(r) * n;
        for (int x = 0; x < n; ++x)
          if (row[x] == top) {
            index = r * n + x;
            return top;
          }
      }
    index = n * n - 1;
    return top;
  }
};

// Sub-pixel offset at (ix, iy) of the plane times scale (products in float, as the
// normalised plane would hold them).
void offset_scaled(const float* plane, int n, float scale, int ix, int iy, SubpixelMethod method, double& ox,
                   double& oy) {
  // (ix, iy) lies in the plane: its neighbours wrap by one step at most.
  const int rows[3] = {iy > 0 ? iy - 1 : n - 1, iy, iy + 1 < n ? iy + 1 : 0};
  const int cols[3] = {ix > 0 ? ix - 1 : n - 1, ix, ix + 1 < n ? ix + 1 : 0};
  double v[3][3];
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) v[j][i] = plane[rows[j] * n + cols[i]] * scale;
  offset_3x3(v, method, ox, oy);
}

}  // namespace

Peak find_peak_scaled(float* raw, int n, float scale, SubpixelMethod method, Peak* alternatives) {
  const int nn = n * n;
  Peak p;
  if (alternatives) alternatives[0] = alternatives[1] = Peak{};
  // Maxima of raw and of raw * scale (scale > 0) are at the same place, and
  // fl(scale * max) = max of fl(scale * raw): the plane need never be scaled.
  // Plane maxima from row maxima (RowMaxima), or by whole walks for windows over
  // 256 px.
  RowMaxima rm;
  const bool by_rows = n <= RowMaxima::kMaxRows;
  if (by_rows) rm.all(raw, n);
  const auto search = [&](float init, int& index) {
    return by_rows ? rm.max_from(raw, n, init, index) : plane_max(raw, nn, init, index);
  };
  const auto changed = [&](const Box& b) {
    if (by_rows) rm.rows(raw, n, b);
  };
  int best;
  const float top = search(raw[0], best) * scale;
  if (!(top > 0) || !std::isfinite(top)) return p;
  const int ix = best % n, iy = best / n;
  double ox, oy;
  offset_scaled(raw, n, scale, ix, iy, method, ox, oy);
  p.found = true;
  p.height = top;
  p.dx = signed_shift(ix, n) + ox;
  p.dy = signed_shift(iy, n) + oy;
  // Second peak: highest value outside the 5x5 box around the first, as find_peak
  // (the box blanked to -inf, the maximum taken from 0). The first candidate of the
  // image-matching check is the maximum with a 5x5 box around the rounded sub-pixel
  // peak zeroed; when that box is the same one (the sub-pixel peak rounds to the
  // integer one: most windows), the maximum outside it serves both, blanked to 0:
  // max(0, values outside) either way, and the first index holding a positive
  // maximum is outside the box.
  const Box first(n, ix, iy, std::min(2, (n - 1) / 2));
  // (The box around the sub-pixel peak only matters for the candidates.)
  const Box around_p = alternatives ? Box(n, static_cast<int>(std::lround(p.dx)), static_cast<int>(std::lround(p.dy)), 2) : first;
  const bool same_box = alternatives && n >= 5 && around_p.rows[0] == first.rows[0] && around_p.cols[0] == first.cols[0];
  Blanked blanked;
  float second_raw;
  int at = 0;
  if (same_box) {
    blanked.blank(raw, n, first, 0.0f);
    changed(first);
    second_raw = search(0.0f, at);
  } else {
    blanked.blank(raw, n, first, -std::numeric_limits<float>::infinity());
    changed(first);
    int unused;
    second_raw = search(0.0f, unused);
    blanked.restore(raw);
    if (alternatives) changed(first);  // the row maxima are needed again only for the candidates
  }
  const float second = second_raw * scale;
  p.peak_ratio = second > 0 ? std::min(1000.0, static_cast<double>(top) / second) : 1000.0;
  if (!alternatives) return p;
  // Candidates: zero a 5x5 box around the last peak's rounded position, search again
  // (sub-pixel fits on the plane as zeroed, as the search sees it).
  if (!same_box) {
    blanked.blank(raw, n, around_p, 0.0f);
    changed(around_p);
    second_raw = search(raw[0], at);
  }
  float m_raw = second_raw;  // maximum of the plane with the box zeroed
  for (int k = 0; k < 2; ++k) {
    const float m = m_raw * scale;
    if (!(m > 0) || !std::isfinite(m)) break;
    Peak& a = alternatives[k];
    a.found = true;
    a.height = m;
    const int ax = at % n, ay = at / n;
    offset_scaled(raw, n, scale, ax, ay, method, ox, oy);
    a.dx = signed_shift(ax, n) + ox;
    a.dy = signed_shift(ay, n) + oy;
    if (k == 1) break;
    const Box around_a(n, static_cast<int>(std::lround(a.dx)), static_cast<int>(std::lround(a.dy)), 2);
    blanked.blank(raw, n, around_a, 0.0f);
    changed(around_a);
    m_raw = search(raw[0], at);
  }
  blanked.restore(raw);
  return p;
}

}  // namespace shakelab::piv
