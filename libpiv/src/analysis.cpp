#include "shakelab/piv/analysis.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <thread>
#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#endif

#include "shakelab/vision/error.hpp"
#include "worker_pool.hpp"

namespace shakelab::piv {
namespace detail {

// Runs work(worker) on `threads` threads (the caller's thread is worker 0).
template <class Work>
void run_workers(int threads, const Work& work) {
  if (threads <= 1) {
    work(0);
    return;
  }
  run_on_workers(threads, std::function<void(int)>(std::cref(work)));  // parked pool threads (worker_pool.hpp)
}

constexpr int kChunk = 32;  // windows per work item

int resolve_threads(int threads) {
  if (threads > 0) return threads;
  return std::max(1u, std::thread::hardware_concurrency());
}

// Bilinear interpolation of a field's grid at (x, y), clamped; only usable
// (valid/replaced) nodes carry weight. Returns false when none does.
bool interpolate_usable(const VectorField& f, double x, double y, double& u, double& v) {
  int ix, iy;
  double tx, ty;
  grid_position(f.x_px, x, ix, tx);
  grid_position(f.y_px, y, iy, ty);
  double su = 0, sv = 0, sw = 0;
  for (int dy = 0; dy <= 1; ++dy)
    for (int dx = 0; dx <= 1; ++dx) {
      const int jx = std::min(ix + dx, f.nx - 1), jy = std::min(iy + dy, f.ny - 1);
      const double w = (dx ? tx : 1 - tx) * (dy ? ty : 1 - ty);
      const std::size_t j = f.at(jx, jy);
      if (w <= 0 || (f.flag[j] != Flag::kValid && f.flag[j] != Flag::kReplaced)) continue;
      su += w * f.u[j];
      sv += w * f.v[j];
      sw += w;
    }
  if (sw <= 1e-9) {
    u = v = 0;
    return false;
  }
  u = su / sw;
  v = sv / sw;
  return true;
}

// 3x3 [1 2 1] x [1 2 1] smoothing over usable nodes (a predictor, never output).
VectorField smooth(const VectorField& f) {
  VectorField s = f;
  for (int iy = 0; iy < f.ny; ++iy)
    for (int ix = 0; ix < f.nx; ++ix) {
      const std::size_t i = f.at(ix, iy);
      if (f.flag[i] != Flag::kValid && f.flag[i] != Flag::kReplaced) continue;
      double su = 0, sv = 0, sw = 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int jx = ix + dx, jy = iy + dy;
          if (jx < 0 || jy < 0 || jx >= f.nx || jy >= f.ny) continue;
          const std::size_t j = f.at(jx, jy);
          if (f.flag[j] != Flag::kValid && f.flag[j] != Flag::kReplaced) continue;
          const double w = (dx ? 1 : 2) * (dy ? 1 : 2);
          su += w * f.u[j];
          sv += w * f.v[j];
          sw += w;
        }
      s.u[i] = static_cast<float>(su / sw);
      s.v[i] = static_cast<float>(sv / sw);
    }
  return s;
}

// Per-window static mask: 1 where more than max_masked_fraction of the window is
// masked. (The no-texture mask is decided in correlate_windows, from the window
// energy it computes anyway.)
std::vector<std::uint8_t> window_mask(const WindowGrid& g, const MaskImage* mask, double max_masked_fraction) {
  std::vector<std::uint8_t> out(static_cast<std::size_t>(g.nx) * g.ny, 0);
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix) {
      const int x0 = g.x0(ix), y0 = g.y0(iy);
      bool masked = false;
      if (mask) {
        std::size_t count = 0;
        for (int y = y0; y < y0 + g.n; ++y) {
          const auto* r = mask->row(y);
          for (int x = x0; x < x0 + g.n; ++x) count += r[x] != 0;
        }
        masked = static_cast<double>(count) > max_masked_fraction * g.n * g.n;
      }
      out[static_cast<std::size_t>(iy) * g.nx + ix] = masked ? 1 : 0;
    }
  return out;
}

// Copies an n x n window at (x0, y0) into w as it is and returns its energy about
// the mean, sum (w - mean)^2. The mean is not subtracted here: the correlator
// zeroes the DC bin of the spectra instead (FftCorrelator::correlate_inputs),
// which is the same correlation as that of the zero-mean windows, and saves a
// second walk over every window. Sums of w - w[0] (the first pixel): a flat window
// gives exactly 0, and the cancellation in sum d^2 - (sum d)^2 / n^2 is small.
// Eight float lanes (GCC's vector extension: one AVX register in the AVX2 clone, two
// SSE registers in the baseline one; no FMA in either, so the same values): windows
// of <= 64^2 values in [0, 1], float sums are exact enough.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
double extract(const FloatImage& img, int x0, int y0, int n, float* w) {
  typedef float V8 __attribute__((vector_size(32)));
  const float c0 = img.row(y0)[x0];
  const V8 c = {c0, c0, c0, c0, c0, c0, c0, c0};
  V8 s = {}, q = {};
  double tail_s = 0, tail_q = 0;
  for (int y = 0; y < n; ++y) {
    const float* r = img.row(y0 + y) + x0;
    float* o = w + static_cast<std::ptrdiff_t>(y) * n;
    int x = 0;
    for (; x + 8 <= n; x += 8) {
      V8 a;
      std::memcpy(&a, r + x, sizeof a);
      std::memcpy(o + x, &a, sizeof a);
      const V8 da = a - c;
      s += da;
      q += da * da;
    }
    for (; x < n; ++x) {
      o[x] = r[x];
      const double d = static_cast<double>(r[x]) - c0;
      tail_s += d;
      tail_q += d * d;
    }
  }
  double sum = tail_s, sq = tail_q;
  // Lanes l and l + 4 combined as the two SSE registers of the earlier version were.
  for (int l = 0; l < 4; ++l) sum += static_cast<double>(s[l]) + s[l + 4], sq += static_cast<double>(q[l]) + q[l + 4];
  return std::max(0.0, sq - sum * sum / (static_cast<double>(n) * n));
}

struct PassSetup {
  WindowGrid g;
  std::vector<std::uint8_t> masked;
  std::vector<int> sx, sy;  // integer window offsets (b relative to a); empty = none
};

// Where window i of the pass lies in a (xa, ya) and in b (xb, yb).
void window_origins(const PassSetup& ps, int i, const FloatImage& a, const FloatImage& b, int& xa, int& ya, int& xb,
                    int& yb) {
  const WindowGrid& g = ps.g;
  const int n = g.n, ix = i % g.nx, iy = i / g.nx;
  xa = g.x0(ix), ya = g.y0(iy), xb = xa, yb = ya;
  if (!ps.sx.empty()) {
    const int sx = ps.sx[static_cast<std::size_t>(i)], sy = ps.sy[static_cast<std::size_t>(i)];
    // Symmetric offset: a moves back by half, b forward by the rest.
    const int hx = static_cast<int>(std::floor(sx / 2.0)), hy = static_cast<int>(std::floor(sy / 2.0));
    xa = std::clamp(xa - hx, 0, a.width() - n);
    ya = std::clamp(ya - hy, 0, a.height() - n);
    xb = std::clamp(g.x0(ix) + sx - hx, 0, b.width() - n);
    yb = std::clamp(g.y0(iy) + sy - hy, 0, b.height() - n);
  }
}

// Correlates every unmasked window of the pass. With `sum_planes`, adds each raw
// plane into it and the window energies into `sum_energy` (2 per window: a, b), so
// that the ensemble is normalised once, by sqrt(sum ea * sum eb) (windows with more
// particles weigh more), and leaves `peaks` alone; otherwise finds the
// peak of each. `eff_x/eff_y` receive the integer offsets actually used (after
// clamping windows into the image).
void correlate_windows(const FloatImage& a, const FloatImage& b, PassSetup& ps, double min_texture,
                       const std::shared_ptr<const FftPlans>& plans, SubpixelMethod method, int threads, std::vector<Peak>* peaks,
                       std::vector<int>& eff_x, std::vector<int>& eff_y, float* sum_planes,
                       double* sum_energy = nullptr, std::vector<Peak>* alternatives = nullptr) {
  const WindowGrid& g = ps.g;
  const int n = g.n, count = g.nx * g.ny;
  const std::size_t nn = static_cast<std::size_t>(n) * n;
  eff_x.assign(static_cast<std::size_t>(count), 0);
  eff_y.assign(static_cast<std::size_t>(count), 0);
  if (peaks) peaks->assign(static_cast<std::size_t>(count), Peak{});
  if (alternatives) alternatives->assign(2 * static_cast<std::size_t>(count), Peak{});
  std::atomic<int> next{0};
  run_workers(threads, [&](int) {
    FftCorrelator corr(plans);
    // Windows are extracted straight into the correlator's FFT inputs and the peak
    // is searched in its output, scaled on the fly (no copies, no normalisation pass).
    float* const wa = corr.window_a();
    float* const wb = corr.window_b();
    // Windows are taken in chunks of kChunk consecutive ones: fewer atomic
    // operations and no two threads writing the same cache lines of the outputs.
    for (int c; (c = next.fetch_add(kChunk)) < count;)
      for (int i = c; i < std::min(c + kChunk, count); ++i) {
        if (ps.masked[static_cast<std::size_t>(i)]) continue;
        int xa, ya, xb, yb;
        window_origins(ps, i, a, b, xa, ya, xb, yb);
        eff_x[static_cast<std::size_t>(i)] = xb - xa;
        eff_y[static_cast<std::size_t>(i)] = yb - ya;
        const double ea = extract(a, xa, ya, n, wa);
        // No texture (s.d. of window a below min_texture): masked, not invalid. Each
        // window's byte is written by one thread only.
        if (min_texture > 0 && ea < min_texture * min_texture * static_cast<double>(nn)) {
          ps.masked[static_cast<std::size_t>(i)] = 1;
          continue;
        }
        const double eb = extract(b, xb, yb, n, wb);
        // Flat windows (blank, saturated) have no peak: leave Peak{} (found = false).
        if (!(ea > 1e-10 * static_cast<double>(nn)) || !(eb > 1e-10 * static_cast<double>(nn))) continue;
        corr.correlate_inputs();
        float* plane = corr.plane();
        if (sum_planes) {
          float* dst = sum_planes + static_cast<std::size_t>(i) * nn;
          for (std::size_t k = 0; k < nn; ++k) dst[k] += plane[k];
          sum_energy[2 * i] += ea;
          sum_energy[2 * i + 1] += eb;
        } else {
          const float norm = static_cast<float>(1.0 / std::sqrt(ea * eb));
          // The primary peak and, for the image-matching check, two secondary ones
          // (the plane with a 5x5 box zeroed around each peak found so far).
          (*peaks)[static_cast<std::size_t>(i)] =
              find_peak_scaled(plane, n, norm, method, alternatives ? alternatives->data() + 2 * static_cast<std::size_t>(i) : nullptr);
        }
      }
  });
}

// The image-matching candidates of window i of the last pass (the primary peak and
// two secondary ones, as displacements; NaN = none), correlated again on demand:
// the same windows, plans and peak search as the pass (find_peak_scaled gives the
// same primary peak with or without the secondary ones), so the same values the
// pass would have stored for every window. Thread-safe (its own correlator per call).
struct LazyCandidates {
  const FloatImage* ia = nullptr;
  const FloatImage* ib = nullptr;
  PassSetup ps;
  bool deform = false;
  std::vector<float> bu, bv;  // the pass's predictor
  std::shared_ptr<const FftPlans> plans;
  double min_texture = 0;
  SubpixelMethod method = SubpixelMethod::kGauss3;

  void operator()(std::size_t i, float* u, float* v) const {
    for (int k = 0; k < 3; ++k) u[k] = v[k] = std::nanf("");
    if (!ia || i >= ps.masked.size() || ps.masked[i]) return;
    const int n = ps.g.n;
    const std::size_t nn = static_cast<std::size_t>(n) * n;
    int xa, ya, xb, yb;
    window_origins(ps, static_cast<int>(i), *ia, *ib, xa, ya, xb, yb);
    FftCorrelator corr(plans);
    const double ea = extract(*ia, xa, ya, n, corr.window_a());
    if (min_texture > 0 && ea < min_texture * min_texture * static_cast<double>(nn)) return;
    const double eb = extract(*ib, xb, yb, n, corr.window_b());
    if (!(ea > 1e-10 * static_cast<double>(nn)) || !(eb > 1e-10 * static_cast<double>(nn))) return;
    corr.correlate_inputs();
    const float norm = static_cast<float>(1.0 / std::sqrt(ea * eb));
    Peak alt[2];
    const Peak p = find_peak_scaled(corr.plane(), n, norm, method, alt);
    const double base_u = (deform ? bu[i] : 0.0) + (xb - xa), base_v = (deform ? bv[i] : 0.0) + (yb - ya);
    const Peak* pk[3] = {&p, &alt[0], &alt[1]};
    for (int k = 0; k < 3; ++k)
      if (pk[k]->found) {
        u[k] = static_cast<float>(base_u + pk[k]->dx);
        v[k] = static_cast<float>(base_v + pk[k]->dy);
      }
  }
};

VectorField empty_field(const WindowGrid& g) {
  VectorField f;
  f.resize(g.nx, g.ny);
  f.window_px = g.n;
  f.step_px = g.step;
  for (int ix = 0; ix < g.nx; ++ix) f.x_px.push_back(g.xc(ix));
  for (int iy = 0; iy < g.ny; ++iy) f.y_px.push_back(g.yc(iy));
  return f;
}

double rms_change(const VectorField& a, const VectorField& b) {
  double s = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a.flag[i] == Flag::kValid && b.flag[i] == Flag::kValid) {
      s += (a.u[i] - b.u[i]) * (a.u[i] - b.u[i]) + (a.v[i] - b.v[i]) * (a.v[i] - b.v[i]);
      ++n;
    }
  return n ? std::sqrt(s / n) : 0.0;
}

}  // namespace detail

using namespace detail;

void PivOptions::validate() const {
  if (windows_px.empty()) throw Error("windows_px: expected at least one window size");
  for (std::size_t i = 0; i < windows_px.size(); ++i) {
    if (windows_px[i] < 4)
      throw Error("windows_px: window " + std::to_string(windows_px[i]) + " px is too small (expected >= 4 px)");
    if (i > 0 && windows_px[i] > windows_px[i - 1])
      throw Error("windows_px: window sizes must not grow from pass to pass (" +
                  std::to_string(windows_px[i - 1]) + " then " + std::to_string(windows_px[i]) + ")");
  }
  if (!(overlap >= 0 && overlap < 1))
    throw Error("overlap " + std::to_string(overlap) + ": expected a fraction in [0, 1)");
  if (final_iterations < 0) throw Error("final_iterations: expected >= 0");
  // Each repeat is a full correlation pass; beyond 100 nothing converges further
  // that did not converge already, and huge counts only look like a hang.
  if (final_iterations > 100) throw Error("final_iterations " + std::to_string(final_iterations) + ": expected <= 100");
  if (!(iteration_tolerance_px >= 0)) throw Error("iteration_tolerance_px: expected >= 0");
  if (!(residual_tolerance_px >= 0)) throw Error("residual_tolerance_px: expected >= 0 (0 = off)");
  if (!(min_texture >= 0)) throw Error("min_texture: expected >= 0");
  if (!(max_masked_fraction >= 0 && max_masked_fraction <= 1))
    throw Error("max_masked_fraction: expected in [0, 1]");
  if (threads < 0) throw Error("threads: expected >= 0 (0 = all cores)");
  {
    // More workers than 4x the cores only adds stacks and FFT buffers (thousands of
    // threads exhausted the machine: issue 15).
    const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
    if (threads > 4 * cores)
      throw Error("threads " + std::to_string(threads) + ": expected <= " + std::to_string(4 * cores) +
                  " (4 x the " + std::to_string(cores) + " cores of this machine)");
  }
  validation.validate();
}

void PivOptions::validate_for(int width, int height) const {
  validate();
  if (width < windows_px[0] || height < windows_px[0])
    throw Error("windows_px: the first window (" + std::to_string(windows_px[0]) + " px) is larger than the image (" +
                std::to_string(width) + "x" + std::to_string(height) + " px)");
}

int PivOptions::step_px(int pass) const {
  const int n = windows_px[static_cast<std::size_t>(pass)];
  return std::max(1, static_cast<int>(std::lround(n * (1.0 - overlap))));
}

WindowGrid make_grid(int width, int height, int n, int step) {
  WindowGrid g;
  g.n = n;
  g.step = step;
  g.nx = (width - n) / step + 1;
  g.ny = (height - n) / step + 1;
  g.x_margin = (width - ((g.nx - 1) * step + n)) / 2;
  g.y_margin = (height - ((g.ny - 1) * step + n)) / 2;
  return g;
}

void to_float(vision::ImageView<std::uint16_t> in, int bit_depth, FloatImage& out) {
  out.resize(in.width(), in.height());
  const float s = 1.0f / static_cast<float>((1u << bit_depth) - 1u);
  for (int y = 0; y < in.height(); ++y) {
    const auto* r = in.row(y);
    float* o = out.row(y);
    for (int x = 0; x < in.width(); ++x) o[x] = r[x] * s;
  }
}

const char* to_string(Interpolation i) { return i == Interpolation::kBSpline ? "bspline" : "bicubic"; }

namespace {
// Recursive cubic B-spline prefilter (Unser, IEEE Signal Proc. Mag. 16:22, 1999),
// mirror-symmetric boundaries, applied along rows and then along columns. The
// column pass runs the recursion over whole rows at a time, so memory is walked
// contiguously (a strided column walk is several times slower on large images).
constexpr float kPole = -0.26794919243f;  // sqrt(3) - 2
constexpr int kInitTerms = 13;            // |z|^13 < 1e-7: the truncated causal sum is exact in float

// The filter along rows (gain (1 - z)(1 - 1/z) = 6, causal initial value from the
// first kInitTerms samples, causal recursion, mirror end, anticausal recursion) on
// up to 8 rows at once, the same operations per row in the same order: the two
// recursions are chains of dependent multiply-adds, and interleaving
// independent rows hides their latency (one row at a time ran at one element per
// add latency).
void prefilter_rows(float* const* r, int count, int n) {
  if (n < 2) return;
  const float z = kPole;
  for (int j = 0; j < count; ++j) {
    float* c = r[j];
    for (int k = 0; k < n; ++k) c[k] *= 6.0f;
    float sum = c[0], zk = z;
    for (int k = 1; k < std::min(n, kInitTerms); ++k, zk *= z) sum += zk * c[k];
    c[0] = sum;
  }
  for (int k = 1; k < n; ++k)
    for (int j = 0; j < count; ++j) r[j][k] += z * r[j][k - 1];
  for (int j = 0; j < count; ++j) r[j][n - 1] = z / (z * z - 1) * (r[j][n - 1] + z * r[j][n - 2]);
  for (int k = n - 2; k >= 0; --k)
    for (int j = 0; j < count; ++j) r[j][k] = z * (r[j][k + 1] - r[j][k]);
}

#if defined(__GNUC__) && defined(__x86_64__)
#define SHAKELAB_PIV_PREFILTER_AVX2 1
// 8 x 8 transpose of eight registers (rows in, columns out).
__attribute__((target("avx2"))) inline void transpose8(__m256* r) {
  const __m256 t0 = _mm256_unpacklo_ps(r[0], r[1]), t1 = _mm256_unpackhi_ps(r[0], r[1]);
  const __m256 t2 = _mm256_unpacklo_ps(r[2], r[3]), t3 = _mm256_unpackhi_ps(r[2], r[3]);
  const __m256 t4 = _mm256_unpacklo_ps(r[4], r[5]), t5 = _mm256_unpackhi_ps(r[4], r[5]);
  const __m256 t6 = _mm256_unpacklo_ps(r[6], r[7]), t7 = _mm256_unpackhi_ps(r[6], r[7]);
  const __m256 s0 = _mm256_shuffle_ps(t0, t2, 0x44), s1 = _mm256_shuffle_ps(t0, t2, 0xEE);
  const __m256 s2 = _mm256_shuffle_ps(t1, t3, 0x44), s3 = _mm256_shuffle_ps(t1, t3, 0xEE);
  const __m256 s4 = _mm256_shuffle_ps(t4, t6, 0x44), s5 = _mm256_shuffle_ps(t4, t6, 0xEE);
  const __m256 s6 = _mm256_shuffle_ps(t5, t7, 0x44), s7 = _mm256_shuffle_ps(t5, t7, 0xEE);
  r[0] = _mm256_permute2f128_ps(s0, s4, 0x20);
  r[1] = _mm256_permute2f128_ps(s1, s5, 0x20);
  r[2] = _mm256_permute2f128_ps(s2, s6, 0x20);
  r[3] = _mm256_permute2f128_ps(s3, s7, 0x20);
  r[4] = _mm256_permute2f128_ps(s0, s4, 0x31);
  r[5] = _mm256_permute2f128_ps(s1, s5, 0x31);
  r[6] = _mm256_permute2f128_ps(s2, s6, 0x31);
  r[7] = _mm256_permute2f128_ps(s3, s7, 0x31);
}

// prefilter_rows for exactly 8 rows of n >= 8 values, the rows in the eight lanes of
// one AVX register: transposed into t (n x 8 floats, 8 x 8 tiles; the last tile
// overlaps the one before when n is not a multiple of 8), the same multiplies and
// adds per row in the same order (no FMA: the same values), transposed back. The
// scalar version waited on the add latency of each row's recursion in turn.
__attribute__((target("avx2"))) inline void tile_to(float* const* r, int x, float* t) {
  __m256 v[8];
  for (int j = 0; j < 8; ++j) v[j] = _mm256_loadu_ps(r[j] + x);
  transpose8(v);
  for (int k = 0; k < 8; ++k) _mm256_storeu_ps(t + 8 * (x + k), v[k]);
}
__attribute__((target("avx2"))) inline void tile_from(float* const* r, int x, const float* t) {
  __m256 v[8];
  for (int k = 0; k < 8; ++k) v[k] = _mm256_loadu_ps(t + 8 * (x + k));
  transpose8(v);
  for (int j = 0; j < 8; ++j) _mm256_storeu_ps(r[j] + x, v[j]);
}

__attribute__((target("avx2"))) void prefilter_rows8_avx2(float* const* r, int n, float* t) {
  const float z = kPole;
  for (int x = 0;; x += 8) {
    tile_to(r, std::min(x, n - 8), t);
    if (x + 8 >= n) break;
  }
  const __m256 six = _mm256_set1_ps(6.0f), vz = _mm256_set1_ps(z);
#define at(k) (t + 8 * (k))
  for (int k = 0; k < n; ++k) _mm256_storeu_ps(at(k), _mm256_mul_ps(_mm256_loadu_ps(at(k)), six));
  {
    __m256 sum = _mm256_loadu_ps(at(0));
    float zk = z;
    for (int k = 1; k < std::min(n, kInitTerms); ++k, zk *= z)
      sum = _mm256_add_ps(sum, _mm256_mul_ps(_mm256_set1_ps(zk), _mm256_loadu_ps(at(k))));
    _mm256_storeu_ps(at(0), sum);
  }
  __m256 prev = _mm256_loadu_ps(at(0));
  for (int k = 1; k < n; ++k) {
    prev = _mm256_add_ps(_mm256_loadu_ps(at(k)), _mm256_mul_ps(vz, prev));
    _mm256_storeu_ps(at(k), prev);
  }
  {
    const __m256 g = _mm256_set1_ps(z / (z * z - 1));
    prev = _mm256_mul_ps(g, _mm256_add_ps(_mm256_loadu_ps(at(n - 1)), _mm256_mul_ps(vz, _mm256_loadu_ps(at(n - 2)))));
    _mm256_storeu_ps(at(n - 1), prev);
  }
  for (int k = n - 2; k >= 0; --k) {
    prev = _mm256_mul_ps(vz, _mm256_sub_ps(prev, _mm256_loadu_ps(at(k))));
    _mm256_storeu_ps(at(k), prev);
  }
  for (int x = 0;; x += 8) {
    tile_from(r, std::min(x, n - 8), t);
    if (x + 8 >= n) break;
  }
#undef at
}

bool prefilter_has_avx2() {
  static const bool yes = !std::getenv("SHAKELAB_NO_AVX2") && __builtin_cpu_supports("avx2");
  return yes;
}
#endif

// Whole rows at a time: the loops over x vectorise (eight lanes in the AVX2 clone, no
// FMA in either, so the same values).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
void prefilter_columns(FloatImage& c) {
  const int w = c.width(), h = c.height();
  if (h < 2) return;
  const float z = kPole;
  for (int y = 0; y < h; ++y) {
    float* r = c.row(y);
    for (int x = 0; x < w; ++x) r[x] *= 6.0f;
  }
  std::vector<float> init(c.row(0), c.row(0) + w);
  float zk = z;
  for (int k = 1; k < std::min(h, kInitTerms); ++k, zk *= z) {
    const float* r = c.row(k);
    for (int x = 0; x < w; ++x) init[x] += zk * r[x];
  }
  std::copy(init.begin(), init.end(), c.row(0));
  for (int y = 1; y < h; ++y) {
    float* r = c.row(y);
    const float* p = c.row(y - 1);
    for (int x = 0; x < w; ++x) r[x] += z * p[x];
  }
  {
    float* r = c.row(h - 1);
    const float* p = c.row(h - 2);
    const float g = z / (z * z - 1);
    for (int x = 0; x < w; ++x) r[x] = g * (r[x] + z * p[x]);
  }
  for (int y = h - 2; y >= 0; --y) {
    float* r = c.row(y);
    const float* nx = c.row(y + 1);
    for (int x = 0; x < w; ++x) r[x] = z * (nx[x] - r[x]);
  }
}
}  // namespace

void bspline_prefilter(const FloatImage& img, FloatImage& coeffs) {
  coeffs.resize(img.width(), img.height());  // reuses the allocation
  std::copy(img.data(), img.data() + img.size(), coeffs.data());
  constexpr int kRows = 8;
  std::vector<float> tile(8 * static_cast<std::size_t>(coeffs.width()));  // transposed rows (AVX2 path)
  for (int y = 0; y < coeffs.height(); y += kRows) {
    float* rows[kRows];
    const int count = std::min(kRows, coeffs.height() - y);
    for (int j = 0; j < count; ++j) rows[j] = coeffs.row(y + j);
#ifdef SHAKELAB_PIV_PREFILTER_AVX2
    if (count == kRows && coeffs.width() >= 8 && prefilter_has_avx2()) {
      prefilter_rows8_avx2(rows, coeffs.width(), tile.data());
      continue;
    }
#endif
    prefilter_rows(rows, count, coeffs.width());
  }
  prefilter_columns(coeffs);
}

namespace {

// Four floats in one SSE register (GCC/Clang vector extension; baseline x86-64).
typedef float V4 __attribute__((vector_size(16)));
inline V4 load4(const float* p) {
  V4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

inline int floor_int(float v) {
  const int i = static_cast<int>(v);  // std::floor is a libm call without SSE4.1
  return i - static_cast<int>(v < static_cast<float>(i));  // branch-free: vectorisable
}

template <bool kBSpline>
inline void cubic_weights(float t, float* c) {
  const float t2 = t * t, t3 = t2 * t;
  if constexpr (kBSpline) {
    const float m = 1 - t;
    c[0] = m * m * m * (1.0f / 6);
    c[1] = (3 * t3 - 6 * t2 + 4) * (1.0f / 6);
    c[2] = (-3 * t3 + 3 * t2 + 3 * t + 1) * (1.0f / 6);
    c[3] = t3 * (1.0f / 6);
  } else {  // Keys, a = -0.5
    c[0] = -0.5f * t3 + t2 - 0.5f * t;
    c[1] = 1.5f * t3 - 2.5f * t2 + 1.0f;
    c[2] = -1.5f * t3 + 2.0f * t2 + 0.5f * t;
    c[3] = 0.5f * t3 - 0.5f * t2;
  }
}

// The 4x4 taps of one row of output pixels: out[x] = sum_j wy_j sum_i wx_i
// img(y0 + j, x0 + i), borders replicated. Weights are in planes wxs[q][x].
void taps_row_generic(const FloatImage& img, const int* ix, const int* iy0, const float* const* wxs,
                      const float* const* wys, int x_begin, int x_end, float* o) {
  const int w = img.width(), h = img.height();
  const std::ptrdiff_t st = img.stride();
  for (int x = x_begin; x < x_end; ++x) {
    const int x0 = ix[x], y0 = iy0[x];
    const float wx[4] = {wxs[0][x], wxs[1][x], wxs[2][x], wxs[3][x]};
    const float wy[4] = {wys[0][x], wys[1][x], wys[2][x], wys[3][x]};
    float acc = 0;
    if (x0 >= 0 && y0 >= 0 && x0 + 3 < w && y0 + 3 < h) {
      // 4-wide: column sums over the 4 rows, then the dot product with wx.
      const float* r = img.row(y0) + x0;
      const V4 col = wy[0] * load4(r) + wy[1] * load4(r + st) + wy[2] * load4(r + 2 * st) + wy[3] * load4(r + 3 * st);
      const V4 prod = col * V4{wx[0], wx[1], wx[2], wx[3]};
      acc = (prod[0] + prod[1]) + (prod[2] + prod[3]);
    } else {  // borders replicated
      for (int j = 0; j < 4; ++j) {
        const float* r = img.row(std::clamp(y0 + j, 0, h - 1));
        float rs = 0;
        for (int i = 0; i < 4; ++i) rs += wx[i] * r[std::clamp(x0 + i, 0, w - 1)];
        acc += wy[j] * rs;
      }
    }
    o[x] = acc;
  }
}

#if defined(__GNUC__) && defined(__x86_64__)
#define SHAKELAB_PIV_AVX2 1
// The same with AVX2 + FMA, two output pixels per 256-bit register (the build
// targets baseline x86-64; chosen at run time). Results differ from the generic
// path in the last bits (fused multiply-adds) but depend only on the pixel, never
// on the thread count.
__attribute__((target("avx2,fma"))) void taps_row_avx2(const FloatImage& img, const int* ix, const int* iy0,
                                                      const float* const* wxs, const float* const* wys, int w_out,
                                                      float* o) {
  const int w = img.width(), h = img.height();
  const std::ptrdiff_t st = img.stride();
  const float* base = img.data();
  int x = 0;
  for (; x + 1 < w_out; x += 2) {
    const int xa = ix[x], ya = iy0[x], xb = ix[x + 1], yb = iy0[x + 1];
    const bool inside = xa >= 0 && ya >= 0 && xa + 3 < w && ya + 3 < h && xb >= 0 && yb >= 0 && xb + 3 < w && yb + 3 < h;
    if (!inside) {
      taps_row_generic(img, ix, iy0, wxs, wys, x, x + 2, o);
      continue;
    }
    const float* ra = base + ya * st + xa;
    const float* rb = base + yb * st + xb;
    __m256 col = _mm256_mul_ps(_mm256_set_m128(_mm_loadu_ps(rb), _mm_loadu_ps(ra)),
                               _mm256_set_m128(_mm_set1_ps(wys[0][x + 1]), _mm_set1_ps(wys[0][x])));
    for (int j = 1; j < 4; ++j)
      col = _mm256_fmadd_ps(_mm256_set_m128(_mm_loadu_ps(rb + j * st), _mm_loadu_ps(ra + j * st)),
                            _mm256_set_m128(_mm_set1_ps(wys[j][x + 1]), _mm_set1_ps(wys[j][x])), col);
    const __m256 wx = _mm256_set_ps(wxs[3][x + 1], wxs[2][x + 1], wxs[1][x + 1], wxs[0][x + 1], wxs[3][x], wxs[2][x],
                                    wxs[1][x], wxs[0][x]);
    __m256 prod = _mm256_mul_ps(col, wx);
    prod = _mm256_hadd_ps(prod, prod);  // (p0 + p1), (p2 + p3) in each half
    prod = _mm256_hadd_ps(prod, prod);  // (p0 + p1) + (p2 + p3)
    o[x] = _mm_cvtss_f32(_mm256_castps256_ps128(prod));
    o[x + 1] = _mm_cvtss_f32(_mm256_extractf128_ps(prod, 1));
  }
  taps_row_generic(img, ix, iy0, wxs, wys, x, w_out, o);
}

bool have_avx2() {
  // SHAKELAB_NO_AVX2 (any value) forces the generic path, for comparisons.
  static const bool yes = !std::getenv("SHAKELAB_NO_AVX2") && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return yes;
}
#endif

// Tap origins and cubic weights of a row of sample positions, in loops the compiler
// vectorises (plain restrict pointers; the AVX2 copy is the same source compiled
// for AVX2 + FMA, chosen at run time).
#define SHAKELAB_WEIGHTS_BODY                                                           \
  float* __restrict wx0 = wxs[0].data();                                                \
  float* __restrict wx1 = wxs[1].data();                                                \
  float* __restrict wx2 = wxs[2].data();                                                \
  float* __restrict wx3 = wxs[3].data();                                                \
  float* __restrict wy0 = wys[0].data();                                                \
  float* __restrict wy1 = wys[1].data();                                                \
  float* __restrict wy2 = wys[2].data();                                                \
  float* __restrict wy3 = wys[3].data();                                                \
  for (int x = 0; x < w; ++x) {                                                         \
    const int fx = floor_int(px[x]), fy = floor_int(py[x]);                             \
    ix[x] = fx - 1;                                                                     \
    iy0[x] = fy - 1;                                                                    \
    float c[4];                                                                         \
    cubic_weights<kBSpline>(px[x] - static_cast<float>(fx), c);                         \
    wx0[x] = c[0], wx1[x] = c[1], wx2[x] = c[2], wx3[x] = c[3];                         \
    cubic_weights<kBSpline>(py[x] - static_cast<float>(fy), c);                         \
    wy0[x] = c[0], wy1[x] = c[1], wy2[x] = c[2], wy3[x] = c[3];                         \
  }

template <bool kBSpline>
void weights_row(const float* __restrict px, const float* __restrict py, int w, int* __restrict ix,
                 int* __restrict iy0, std::vector<std::vector<float>>& wxs, std::vector<std::vector<float>>& wys) {
  SHAKELAB_WEIGHTS_BODY
}

#ifdef SHAKELAB_PIV_AVX2
// Eight pixels at a time (GCC does not vectorise the loop above by itself).
template <bool kBSpline>
__attribute__((target("avx2,fma"))) void weights_axis_avx2(const float* p, int* origin, float* c0, float* c1,
                                                         float* c2, float* c3, int x) {
  const __m256 v = _mm256_loadu_ps(p + x);
  const __m256 f = _mm256_floor_ps(v);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(origin + x),
                      _mm256_sub_epi32(_mm256_cvttps_epi32(f), _mm256_set1_epi32(1)));
  const __m256 t = _mm256_sub_ps(v, f), t2 = _mm256_mul_ps(t, t), t3 = _mm256_mul_ps(t2, t);
  __m256 w0, w1, w2, w3;
  if constexpr (kBSpline) {
    const __m256 m = _mm256_sub_ps(_mm256_set1_ps(1), t);
    w0 = _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(m, m), m), _mm256_set1_ps(1.0f / 6));
    w1 = _mm256_mul_ps(_mm256_add_ps(_mm256_sub_ps(_mm256_mul_ps(_mm256_set1_ps(3), t3), _mm256_mul_ps(_mm256_set1_ps(6), t2)), _mm256_set1_ps(4)), _mm256_set1_ps(1.0f / 6));
    w2 = _mm256_mul_ps(_mm256_add_ps(_mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(-3), t3), _mm256_mul_ps(_mm256_set1_ps(3), t2)),
                                                   _mm256_mul_ps(_mm256_set1_ps(3), t)),
                                     _mm256_set1_ps(1)),
                       _mm256_set1_ps(1.0f / 6));
    w3 = _mm256_mul_ps(t3, _mm256_set1_ps(1.0f / 6));
  } else {  // Keys, a = -0.5
    w0 = _mm256_sub_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(-0.5f), t3), t2), _mm256_mul_ps(_mm256_set1_ps(0.5f), t));
    w1 = _mm256_add_ps(_mm256_sub_ps(_mm256_mul_ps(_mm256_set1_ps(1.5f), t3), _mm256_mul_ps(_mm256_set1_ps(2.5f), t2)), _mm256_set1_ps(1));
    w2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(-1.5f), t3), _mm256_mul_ps(_mm256_set1_ps(2), t2)), _mm256_mul_ps(_mm256_set1_ps(0.5f), t));
    w3 = _mm256_sub_ps(_mm256_mul_ps(_mm256_set1_ps(0.5f), t3), _mm256_mul_ps(_mm256_set1_ps(0.5f), t2));
  }
  _mm256_storeu_ps(c0 + x, w0);
  _mm256_storeu_ps(c1 + x, w1);
  _mm256_storeu_ps(c2 + x, w2);
  _mm256_storeu_ps(c3 + x, w3);
}

template <bool kBSpline>
__attribute__((target("avx2,fma"))) void weights_row_avx2(const float* __restrict px, const float* __restrict py, int w,
                                                        int* __restrict ix, int* __restrict iy0,
                                                        std::vector<std::vector<float>>& wxs,
                                                        std::vector<std::vector<float>>& wys) {
  int x = 0;
  for (; x + 8 <= w; x += 8) {
    weights_axis_avx2<kBSpline>(px, ix, wxs[0].data(), wxs[1].data(), wxs[2].data(), wxs[3].data(), x);
    weights_axis_avx2<kBSpline>(py, iy0, wys[0].data(), wys[1].data(), wys[2].data(), wys[3].data(), x);
  }
  for (; x < w; ++x) {  // the last few: as the generic loop
    const int fx = floor_int(px[x]), fy = floor_int(py[x]);
    ix[x] = fx - 1;
    iy0[x] = fy - 1;
    float c[4];
    cubic_weights<kBSpline>(px[x] - static_cast<float>(fx), c);
    for (int q = 0; q < 4; ++q) wxs[static_cast<std::size_t>(q)][static_cast<std::size_t>(x)] = c[q];
    cubic_weights<kBSpline>(py[x] - static_cast<float>(fy), c);
    for (int q = 0; q < 4; ++q) wys[static_cast<std::size_t>(q)][static_cast<std::size_t>(x)] = c[q];
  }
}
#endif
#undef SHAKELAB_WEIGHTS_BODY

#ifdef SHAKELAB_PIV_AVX2
// The cubic weights of eight fractional positions t (AVX2 + FMA).
template <bool kBSpline>
__attribute__((target("avx2,fma"))) inline void weights8(__m256 t, __m256& w0, __m256& w1, __m256& w2, __m256& w3) {
  const __m256 t2 = _mm256_mul_ps(t, t), t3 = _mm256_mul_ps(t2, t);
  if constexpr (kBSpline) {
    // Horner forms with fused multiply-adds (12 operations instead of 20; the same
    // cubics within a float rounding): w1 = 2/3 - t^2 + t^3/2, w2 = 1/6 + t/2 + t^2/2 - t^3/2.
    const __m256 sixth = _mm256_set1_ps(1.0f / 6), half = _mm256_set1_ps(0.5f), m = _mm256_sub_ps(_mm256_set1_ps(1), t);
    w0 = _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(m, m), m), sixth);
    w1 = _mm256_fmadd_ps(t2, _mm256_fmsub_ps(t, half, _mm256_set1_ps(1)), _mm256_set1_ps(2.0f / 3));
    w2 = _mm256_fmadd_ps(t, _mm256_fmadd_ps(t, _mm256_fnmadd_ps(t, half, half), half), sixth);
    w3 = _mm256_mul_ps(t3, sixth);
  } else {  // Keys, a = -0.5
    w0 = _mm256_sub_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(-0.5f), t3), t2), _mm256_mul_ps(_mm256_set1_ps(0.5f), t));
    w1 = _mm256_add_ps(_mm256_sub_ps(_mm256_mul_ps(_mm256_set1_ps(1.5f), t3), _mm256_mul_ps(_mm256_set1_ps(2.5f), t2)), _mm256_set1_ps(1));
    w2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(-1.5f), t3), _mm256_mul_ps(_mm256_set1_ps(2), t2)), _mm256_mul_ps(_mm256_set1_ps(0.5f), t));
    w3 = _mm256_sub_ps(_mm256_mul_ps(_mm256_set1_ps(0.5f), t3), _mm256_mul_ps(_mm256_set1_ps(0.5f), t2));
  }
}

// For deform_row_avx2: whether the eight 4x4 footprints (tap origins fx, fy) sit at
// column fx0 + lane + dx with dx in {-1, 0, 1} and at row fymin + dy with dy in
// {0, 1}, all inside the image with a pixel to spare (columns fx0 - 1 .. fx0 + 11,
// rows fymin .. fymin + 4); then the lane masks of dx = -1, dx = +1 and dy = 1.
__attribute__((target("avx2,fma"))) inline bool near_rows_ok(__m256i fx, __m256i fy, __m256i lane, int fx0, int w, int h,
                                                            int& fymin, __m256& dxm, __m256& dxp, __m256& dy1) {
  if (fx0 < 1 || fx0 + 12 > w) return false;
  const __m256i dx = _mm256_sub_epi32(fx, _mm256_add_epi32(_mm256_set1_epi32(fx0), lane));
  const __m256i one = _mm256_set1_epi32(1), mone = _mm256_set1_epi32(-1);
  if (_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_or_si256(_mm256_cmpgt_epi32(dx, one), _mm256_cmpgt_epi32(mone, dx)))))
    return false;
  __m256i m = _mm256_min_epi32(fy, _mm256_permute2x128_si256(fy, fy, 1));
  m = _mm256_min_epi32(m, _mm256_shuffle_epi32(m, 0x4E));
  m = _mm256_min_epi32(m, _mm256_shuffle_epi32(m, 0xB1));
  fymin = _mm256_cvtsi256_si32(m);
  if (fymin < 0 || fymin + 4 >= h) return false;
  const __m256i dy = _mm256_sub_epi32(fy, m);
  if (_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(dy, one)))) return false;
  dxm = _mm256_castsi256_ps(_mm256_cmpeq_epi32(dx, mone));
  dxp = _mm256_castsi256_ps(_mm256_cmpeq_epi32(dx, one));
  dy1 = _mm256_castsi256_ps(_mm256_cmpeq_epi32(dy, one));
  return true;
}

// One output row of the deformation, eight pixels per step, positions, weights and
// taps in registers (no per-row weight arrays). Sample position of pixel x:
// (x - s u(x, y), y - s v(x, y)), the predictor interpolated bilinearly: along y
// already in ur/vr (grid columns), along x here from cx/tx. Taps: when the eight
// 4x4 footprints are the same rows and consecutive columns (the displacement
// changes by less than a pixel across the eight: most groups), they are read with
// plain loads; otherwise gathered with clamped (border-replicating) coordinates.
// Both ways compute sum_j wy_j (sum_i wx_i img) with the same operations in the same
// order, so a pixel's value does not depend on which way its group took (nor on the
// thread count). Needs w >= 8 (the last group overlaps the one before: each pixel is
// computed on its own, so the overlap gives the same values).
template <bool kBSpline>
__attribute__((target("avx2,fma"))) void deform_row_avx2(const FloatImage& img, const int* cx, const float* tx,
                                                       const float* ur, const float* vr, int nxm, int y, float* o) {
  const int w = img.width(), h = img.height();
  const int st = static_cast<int>(img.stride());
  const float* base = img.data();
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i one = _mm256_set1_epi32(1), top_k = _mm256_set1_epi32(nxm);
  const __m256i x_hi = _mm256_set1_epi32(w - 1), y_hi = _mm256_set1_epi32(h - 1), zero = _mm256_setzero_si256();
  // Far-off positions (absurd predictors) are clamped well outside the image before
  // the integer conversion, so no integer arithmetic below can overflow.
  const __m256 lim_lo = _mm256_set1_ps(-65536.0f), lim_x = _mm256_set1_ps(static_cast<float>(w) + 65536.0f),
               lim_y = _mm256_set1_ps(static_cast<float>(h) + 65536.0f);
  const __m256 yf = _mm256_set1_ps(static_cast<float>(y)), onef = _mm256_set1_ps(1.0f);
  for (int x0 = 0;; x0 += 8) {
    const int x = std::min(x0, w - 8);
    const __m256i k0 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(cx + x));
    const __m256i k1 = _mm256_min_epi32(_mm256_add_epi32(k0, one), top_k);
    const __m256 t = _mm256_loadu_ps(tx + x), mt = _mm256_sub_ps(onef, t);
    const __m256 xf = _mm256_cvtepi32_ps(_mm256_add_epi32(_mm256_set1_epi32(x), lane));
    // The predictor values at the grid columns k0, k1: eight pixels span a few grid
    // columns, so they come from one load of ur and vr (padded by 8) and a lane
    // permutation; a gather (slow) only when the span exceeds 8 columns (step < 2 px).
    const int kmin = cx[x];  // cx is non-decreasing
    __m256 u0, u1, v0, v1;
    if (cx[x + 7] + 1 - kmin <= 7) {
      const __m256i p0 = _mm256_sub_epi32(k0, _mm256_set1_epi32(kmin)), p1 = _mm256_sub_epi32(k1, _mm256_set1_epi32(kmin));
      const __m256 ul = _mm256_loadu_ps(ur + kmin), vl = _mm256_loadu_ps(vr + kmin);
      u0 = _mm256_permutevar8x32_ps(ul, p0);
      u1 = _mm256_permutevar8x32_ps(ul, p1);
      v0 = _mm256_permutevar8x32_ps(vl, p0);
      v1 = _mm256_permutevar8x32_ps(vl, p1);
    } else {
      u0 = _mm256_i32gather_ps(ur, k0, 4);
      u1 = _mm256_i32gather_ps(ur, k1, 4);
      v0 = _mm256_i32gather_ps(vr, k0, 4);
      v1 = _mm256_i32gather_ps(vr, k1, 4);
    }
    const __m256 du = _mm256_add_ps(_mm256_mul_ps(mt, u0), _mm256_mul_ps(t, u1));
    const __m256 dv = _mm256_add_ps(_mm256_mul_ps(mt, v0), _mm256_mul_ps(t, v1));
    const __m256 px = _mm256_min_ps(_mm256_max_ps(_mm256_sub_ps(xf, du), lim_lo), lim_x);
    const __m256 py = _mm256_min_ps(_mm256_max_ps(_mm256_sub_ps(yf, dv), lim_lo), lim_y);
    const __m256 fxf = _mm256_floor_ps(px), fyf = _mm256_floor_ps(py);
    const __m256i fx = _mm256_sub_epi32(_mm256_cvttps_epi32(fxf), one);  // tap origins
    const __m256i fy = _mm256_sub_epi32(_mm256_cvttps_epi32(fyf), one);
    __m256 wx[4], wy[4];
    weights8<kBSpline>(_mm256_sub_ps(px, fxf), wx[0], wx[1], wx[2], wx[3]);
    weights8<kBSpline>(_mm256_sub_ps(py, fyf), wy[0], wy[1], wy[2], wy[3]);
    const int fx0 = _mm256_extract_epi32(fx, 0), fy0 = _mm256_extract_epi32(fy, 0);
    const __m256i same = _mm256_and_si256(_mm256_cmpeq_epi32(fx, _mm256_add_epi32(_mm256_set1_epi32(fx0), lane)),
                                          _mm256_cmpeq_epi32(fy, _mm256_set1_epi32(fy0)));
    const bool plain = _mm256_movemask_ps(_mm256_castsi256_ps(same)) == 0xff && fx0 >= 0 && fx0 + 10 < w && fy0 >= 0 &&
                       fy0 + 3 < h;
    int fymin;
    __m256 dxm, dxp, dy1;
    __m256 acc;
    if (plain) {
      const float* r = base + static_cast<std::ptrdiff_t>(fy0) * st + fx0;
      __m256 s[4];
      for (int j = 0; j < 4; ++j, r += st) {
        s[j] = _mm256_mul_ps(wx[0], _mm256_loadu_ps(r));
        s[j] = _mm256_fmadd_ps(wx[1], _mm256_loadu_ps(r + 1), s[j]);
        s[j] = _mm256_fmadd_ps(wx[2], _mm256_loadu_ps(r + 2), s[j]);
        s[j] = _mm256_fmadd_ps(wx[3], _mm256_loadu_ps(r + 3), s[j]);
      }
      acc = _mm256_mul_ps(wy[0], s[0]);
      for (int j = 1; j < 4; ++j) acc = _mm256_fmadd_ps(wy[j], s[j], acc);
    } else if (near_rows_ok(fx, fy, lane, fx0, w, h, fymin, dxm, dxp, dy1)) {
      // The footprints lie on two neighbouring row sets and shift by at most one
      // column against consecutive ones (the displacement crosses a pixel boundary
      // within the group: most of the groups that are not plain). The taps are
      // plain loads of rows fymin .. fymin + 4 at column offsets -1 .. +4, chosen
      // per lane by blends: the same values the gathers below would fetch, in the
      // same sums (a gather costs about as much as a whole plain group).
      __m256 s[4];
      const float* r = base + static_cast<std::ptrdiff_t>(fymin) * st + fx0 - 1;
      for (int j = 0; j < 4; ++j, r += st) {
        __m256 rv[6];
        for (int q = 0; q < 6; ++q) rv[q] = _mm256_blendv_ps(_mm256_loadu_ps(r + q), _mm256_loadu_ps(r + st + q), dy1);
        for (int i = 0; i < 4; ++i) {
          const __m256 v = _mm256_blendv_ps(_mm256_blendv_ps(rv[i + 1], rv[i], dxm), rv[i + 2], dxp);
          s[j] = i == 0 ? _mm256_mul_ps(wx[0], v) : _mm256_fmadd_ps(wx[i], v, s[j]);
        }
      }
      acc = _mm256_mul_ps(wy[0], s[0]);
      for (int j = 1; j < 4; ++j) acc = _mm256_fmadd_ps(wy[j], s[j], acc);
    } else {
      __m256i col[4];
      for (int i = 0; i < 4; ++i)
        col[i] = _mm256_min_epi32(_mm256_max_epi32(_mm256_add_epi32(fx, _mm256_set1_epi32(i)), zero), x_hi);
      __m256 s[4];
      for (int j = 0; j < 4; ++j) {
        const __m256i row = _mm256_mullo_epi32(
            _mm256_min_epi32(_mm256_max_epi32(_mm256_add_epi32(fy, _mm256_set1_epi32(j)), zero), y_hi), _mm256_set1_epi32(st));
        s[j] = _mm256_mul_ps(wx[0], _mm256_i32gather_ps(base, _mm256_add_epi32(row, col[0]), 4));
        for (int i = 1; i < 4; ++i)
          s[j] = _mm256_fmadd_ps(wx[i], _mm256_i32gather_ps(base, _mm256_add_epi32(row, col[i]), 4), s[j]);
      }
      acc = _mm256_mul_ps(wy[0], s[0]);
      for (int j = 1; j < 4; ++j) acc = _mm256_fmadd_ps(wy[j], s[j], acc);
    }
    _mm256_storeu_ps(o + x, acc);
    if (x + 8 >= w) break;
  }
}
#endif

template <bool kBSpline>
void deform_rows(const FloatImage& img, const VectorField& pred, float s, FloatImage& out, int threads) {
  const int w = img.width(), h = img.height();
  // Column positions in grid units (clamped), precomputed.
  std::vector<int> cx(static_cast<std::size_t>(w));
  std::vector<float> tx(static_cast<std::size_t>(w));
  for (int x = 0; x < w; ++x) {
    double t;
    grid_position(pred.x_px, x + 0.5, cx[x], t);
    tx[x] = static_cast<float>(t);
  }
  const int nxm = pred.nx - 1;
  std::atomic<int> next{0};
  run_workers(threads, [&](int) {
    // Padded by 8: the AVX2 row reads eight values from any grid column (zeros past the end, never used).
    std::vector<float> ur(static_cast<std::size_t>(pred.nx) + 8), vr(static_cast<std::size_t>(pred.nx) + 8);
    std::vector<float> px(static_cast<std::size_t>(w)), py(px.size());
    std::vector<int> ix(px.size()), iy0(px.size());
    std::vector<std::vector<float>> wxs(4, std::vector<float>(px.size())), wys(4, std::vector<float>(px.size()));
    for (int y; (y = next.fetch_add(1)) < h;) {
      int iy;
      double tyd;
      grid_position(pred.y_px, y + 0.5, iy, tyd);
      const float ty = static_cast<float>(tyd);
      const int iy1 = std::min(iy + 1, pred.ny - 1);
      for (int k = 0; k < pred.nx; ++k) {
        ur[k] = s * ((1 - ty) * pred.u[pred.at(k, iy)] + ty * pred.u[pred.at(k, iy1)]);
        vr[k] = s * ((1 - ty) * pred.v[pred.at(k, iy)] + ty * pred.v[pred.at(k, iy1)]);
      }
#ifdef SHAKELAB_PIV_AVX2
      if (w >= 8 && have_avx2()) {
        deform_row_avx2<kBSpline>(img, cx.data(), tx.data(), ur.data(), vr.data(), nxm, y, out.row(y));
        continue;
      }
#endif
      // Structure of arrays per row: positions and weights in loops the compiler
      // vectorises, then the 4x4 taps (gathers) in a scalar loop.
      for (int x = 0; x < w; ++x) {
        const int k0 = cx[x], k1 = std::min(k0 + 1, nxm);
        const float t = tx[x];
        px[x] = x - ((1 - t) * ur[k0] + t * ur[k1]);
        py[x] = y - ((1 - t) * vr[k0] + t * vr[k1]);
      }
      // Integer tap origins and the 4 + 4 cubic weights of every pixel of the row.
#ifdef SHAKELAB_PIV_AVX2
      if (have_avx2())
        weights_row_avx2<kBSpline>(px.data(), py.data(), w, ix.data(), iy0.data(), wxs, wys);
      else
#endif
        weights_row<kBSpline>(px.data(), py.data(), w, ix.data(), iy0.data(), wxs, wys);
      float* o = out.row(y);
      const float* const wxp[4] = {wxs[0].data(), wxs[1].data(), wxs[2].data(), wxs[3].data()};
      const float* const wyp[4] = {wys[0].data(), wys[1].data(), wys[2].data(), wys[3].data()};
#ifdef SHAKELAB_PIV_AVX2
      if (have_avx2()) {
        taps_row_avx2(img, ix.data(), iy0.data(), wxp, wyp, w, o);
        continue;
      }
#endif
      taps_row_generic(img, ix.data(), iy0.data(), wxp, wyp, 0, w, o);
    }
  });
}

}  // namespace

void deform_image(const FloatImage& img, const VectorField& pred, double s, Interpolation method,
                  FloatImage& out, int threads) {
  out.resize(img.width(), img.height());
  threads = resolve_threads(threads);
  if (method == Interpolation::kBSpline)
    deform_rows<true>(img, pred, static_cast<float>(s), out, threads);
  else
    deform_rows<false>(img, pred, static_cast<float>(s), out, threads);
}

PivAnalyzer::PivAnalyzer(PivOptions options) : opt_(std::move(options)) {
  opt_.validate();
  for (int n : opt_.windows_px) {
    bool have = false;
    for (const auto& p : plans_) have = have || p->size() == n;
    if (!have) plans_.push_back(std::make_shared<const FftPlans>(n));
  }
}

PivAnalyzer PivAnalyzer::with_threads(int threads) const {
  PivAnalyzer copy = *this;  // plans_ are shared read-only (FFTW new-array execute is thread-safe)
  copy.opt_.threads = threads;
  copy.opt_.validate();
  return copy;
}

const FftPlans& PivAnalyzer::plans(int n) const {
  for (const auto& p : plans_)
    if (p->size() == n) return *p;
  throw Error("no FFT plans for " + std::to_string(n) + " px windows");
}

std::shared_ptr<const FftPlans> PivAnalyzer::plans_ptr(int n) const {
  for (const auto& p : plans_)
    if (p->size() == n) return p;
  throw Error("no FFT plans for " + std::to_string(n) + " px windows");
}

namespace {

void check_sizes(const PivOptions& opt, int w, int h, const MaskImage*& mask) {
  opt.validate_for(w, h);
  if (mask && !mask->empty() && (mask->width() != w || mask->height() != h))
    throw Error("mask is " + std::to_string(mask->width()) + "x" + std::to_string(mask->height()) +
                " px but the images are " + std::to_string(w) + "x" + std::to_string(h) + " px");
  if (mask && mask->empty()) mask = nullptr;
}

// Predictor (smoothed previous result) interpolated onto this pass's grid.
VectorField predictor_on(const WindowGrid& g, const VectorField* src) {
  VectorField base = empty_field(g);
  if (!src) return base;
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix) {
      double u, v;
      interpolate_usable(*src, g.xc(ix), g.yc(iy), u, v);
      base.u[base.at(ix, iy)] = static_cast<float>(u);
      base.v[base.at(ix, iy)] = static_cast<float>(v);
    }
  return base;
}

// Integer symmetric offsets from the predictor (passes without deformation).
void set_offsets(PassSetup& ps, const VectorField& base) {
  ps.sx.resize(base.size());
  ps.sy.resize(base.size());
  for (std::size_t i = 0; i < base.size(); ++i) {
    ps.sx[i] = static_cast<int>(std::lround(base.u[i]));
    ps.sy[i] = static_cast<int>(std::lround(base.v[i]));
  }
}

// Field from peaks: displacement = predictor (deformation) + integer offset + peak;
// then validation and replacement, with the summary updated.
VectorField assemble(const PassSetup& ps, const VectorField& base, bool deform, const std::vector<Peak>& peaks,
                     const std::vector<int>& ex, const std::vector<int>& ey, const PivOptions& opt, int run,
                     PivSummary& sum) {
  VectorField f = empty_field(ps.g);
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (ps.masked[i]) {
      f.flag[i] = Flag::kMasked;
      continue;
    }
    const Peak& pk = peaks[i];
    if (!pk.found) {
      f.flag[i] = Flag::kInvalid;
      continue;
    }
    const double bu = deform ? base.u[i] : 0.0, bv = deform ? base.v[i] : 0.0;
    f.u[i] = static_cast<float>(bu + ex[i] + pk.dx);
    f.v[i] = static_cast<float>(bv + ey[i] + pk.dy);
    f.peak_ratio[i] = static_cast<float>(pk.peak_ratio);
    f.correlation[i] = static_cast<float>(pk.height);
  }
  const std::size_t unmasked = f.size() - f.count(Flag::kMasked);
  const std::size_t rejected = f.count(Flag::kInvalid) + detect_outliers(f, opt.validation, resolve_threads(opt.threads));
  sum.rejected_per_pass.push_back(rejected);
  sum.vectors_per_pass.push_back(f.size());
  if (run == 0 && unmasked > 0 && 3 * rejected > unmasked)
    sum.warnings.push_back("first pass: " + std::to_string(rejected) + " of " + std::to_string(unmasked) +
                           " vectors failed validation (more than a third): displacements may exceed a quarter "
                           "of the first window (" + std::to_string(ps.g.n) + " px), or seeding is too low");
  replace_outliers(f, opt.validation);
  ++sum.passes_run;
  return f;
}

// The pass schedule shared by single-pair and ensemble analysis: grids, masks,
// predictor, offsets or deformation flag, repeats of the last pass until the change
// is below tolerance. `run_pass(run, setup, predictor, deform)` correlates and
// returns the validated field of one pass.
template <class RunPass>
VectorField run_passes(const PivOptions& opt, int w, int h, const MaskImage* mask, PivSummary& sum,
                       const RunPass& run_pass) {
  sum = PivSummary{};
  const int passes = static_cast<int>(opt.windows_px.size());
  VectorField prev, pred;
  const int total_runs = passes + opt.final_iterations;
  for (int run = 0; run < total_runs; ++run) {
    const int p = std::min(run, passes - 1);
    PassSetup ps;
    ps.g = make_grid(w, h, opt.windows_px[static_cast<std::size_t>(p)], opt.step_px(p));
    ps.masked = window_mask(ps.g, mask, opt.max_masked_fraction);
    const VectorField base = predictor_on(ps.g, run > 0 ? &pred : nullptr);
    const bool deform = run > 0 && opt.deform;
    if (run > 0 && !deform) set_offsets(ps, base);
    VectorField f = run_pass(run, ps, base, deform);
    if (run >= passes) {
      sum.last_change_px = rms_change(f, prev);
      prev = std::move(f);
      if (sum.last_change_px < opt.iteration_tolerance_px) break;
    } else if (run == passes - 1 && run > 0) {
      // First pass at the last window size, made on a predictor: its change is the
      // measured residual (the correction of the predictor). Below
      // residual_tolerance_px a repeat has nothing left to correct for an unbiased
      // (Gaussian) fit (analysis.hpp; docs/piv.md, "Passes"): no repeats.
      sum.last_change_px = rms_change(f, base);
      prev = std::move(f);
      const bool unbiased_fit = opt.subpixel == SubpixelMethod::kGauss3 || opt.subpixel == SubpixelMethod::kGauss2d;
      if (unbiased_fit && sum.last_change_px < opt.residual_tolerance_px) break;
    } else {
      prev = std::move(f);
    }
    if (run + 1 < total_runs) pred = opt.smooth_predictor ? smooth(prev) : prev;
  }
  return prev;
}

}  // namespace

VectorField PivAnalyzer::analyze(const FloatImage& a, const FloatImage& b, const MaskImage* mask,
                                 PivSummary* summary, PivWorkspace* workspace) const {
  const int w = a.width(), h = a.height();
  if (b.width() != w || b.height() != h)
    throw Error("image pair of different sizes: " + std::to_string(w) + "x" + std::to_string(h) + " and " +
                std::to_string(b.width()) + "x" + std::to_string(b.height()) + " px");
  check_sizes(opt_, w, h, mask);
  const int threads = resolve_threads(opt_.threads);
  PivSummary local;
  PivSummary& sum = summary ? *summary : local;
  PivWorkspace local_ws;
  PivWorkspace& ws = workspace ? *workspace : local_ws;
  FloatImage &da = ws.deformed_a, &db = ws.deformed_b, &ca = ws.coeff_a, &cb = ws.coeff_b;
  std::vector<Peak>& peaks = ws.peaks;
  std::vector<int>&ex = ws.ex, &ey = ws.ey;  // reused: see PivWorkspace
  const bool bspline = opt_.deform && opt_.interpolation == Interpolation::kBSpline;
  if (bspline) {
    // The two prefilters are independent: one thread each when there are two.
    run_workers(std::min(threads, 2), [&](int t) {
      if (t == 0 || threads < 2) bspline_prefilter(a, ca);
      if (t == 1 || threads < 2) bspline_prefilter(b, cb);
    });
  }
  const bool match = opt_.validation.match_margin > 0;
  MatchCandidates& cand = ws.candidates;
  cand.per_vector = 0;
  cand.u.clear();
  cand.v.clear();
  LazyCandidates last;
  VectorField out = run_passes(opt_, w, h, mask, sum, [&](int run, PassSetup& ps, const VectorField& base, bool deform) {
    // The image-matching candidates are only used from the pass returned, which is
    // never one before the last window size: those passes skip them (their peak
    // search is then one maximum search shorter).
    const bool candidates = match && run + 1 >= static_cast<int>(opt_.windows_px.size());
    const FloatImage* ia = &a;
    const FloatImage* ib = &b;
    if (deform) {
      deform_image(bspline ? ca : a, base, +0.5, opt_.interpolation, da, threads);
      deform_image(bspline ? cb : b, base, -0.5, opt_.interpolation, db, threads);
      ia = &da;
      ib = &db;
    }
    correlate_windows(*ia, *ib, ps, opt_.min_texture, plans_ptr(ps.g.n), opt_.subpixel, threads, &peaks, ex, ey, nullptr,
                      nullptr, nullptr);
    if (candidates) {
      // The image-matching candidates of this pass (the last one run is the one
      // returned): the primary peak as measured (before validation) and two secondary
      // peaks, found on demand (LazyCandidates) for the few vectors the check's first
      // question does not clear, from this pass's windows as correlated here.
      last.ia = ia;
      last.ib = ib;
      last.ps = ps;
      last.deform = deform;
      last.bu = base.u;
      last.bv = base.v;
    }
    return assemble(ps, base, deform, peaks, ex, ey, opt_, run, sum);
  });
  if (match) {
    last.plans = plans_ptr(last.ps.g.n);
    last.min_texture = opt_.min_texture;
    last.method = opt_.subpixel;
    cand.per_vector = 3;
    cand.lazy = [](const void* c, std::size_t i, float* u, float* v) { (*static_cast<const LazyCandidates*>(c))(i, u, v); };
    cand.lazy_context = &last;
    sum.match = image_match_check(a, b, out, cand, opt_.validation, threads);
    cand.lazy = nullptr;
    cand.lazy_context = nullptr;
  }
  return out;
}

VectorField PivAnalyzer::analyze_ensemble(const PairSource& pairs, int w, int h, const MaskImage* mask,
                                          PivSummary* summary, std::int64_t* pairs_used) const {
  check_sizes(opt_, w, h, mask);
  const int threads = resolve_threads(opt_.threads);
  PivSummary local;
  PivSummary& sum = summary ? *summary : local;
  FloatImage a, b, da, db, ca, cb;
  const bool bspline = opt_.interpolation == Interpolation::kBSpline;
  std::vector<Peak> peaks;
  std::vector<int> ex, ey;
  std::vector<float> planes;
  std::vector<double> energy;
  std::int64_t used = 0;
  VectorField out = run_passes(opt_, w, h, mask, sum, [&](int run, PassSetup& ps, const VectorField& base,
                                                                 bool deform) {
    const int n = ps.g.n;
    const std::size_t nn = static_cast<std::size_t>(n) * n;
    planes.assign(nn * ps.masked.size(), 0.0f);
    energy.assign(2 * ps.masked.size(), 0.0);
    std::int64_t k = 0;
    for (; pairs(k, a, b); ++k) {
      if (a.width() != w || a.height() != h || b.width() != w || b.height() != h)
        throw Error("ensemble pair " + std::to_string(k) + " is not " + std::to_string(w) + "x" + std::to_string(h) + " px");
      const FloatImage* ia = &a;
      const FloatImage* ib = &b;
      if (deform) {
        if (bspline) {
          bspline_prefilter(a, ca);
          bspline_prefilter(b, cb);
        }
        deform_image(bspline ? ca : a, base, +0.5, opt_.interpolation, da, threads);
        deform_image(bspline ? cb : b, base, -0.5, opt_.interpolation, db, threads);
        ia = &da;
        ib = &db;
      }
      correlate_windows(*ia, *ib, ps, 0.0, plans_ptr(n), opt_.subpixel, threads, nullptr, ex, ey, planes.data(),
                        energy.data());
    }
    if (k == 0) throw Error("ensemble: no image pairs");
    used = k;
    peaks.assign(ps.masked.size(), Peak{});
    for (std::size_t i = 0; i < ps.masked.size(); ++i) {
      const double e = energy[2 * i] * energy[2 * i + 1];
      if (ps.masked[i] || !(e > 0)) continue;
      float* pl = planes.data() + i * nn;
      const float inv = static_cast<float>(1.0 / std::sqrt(e));
      for (std::size_t q = 0; q < nn; ++q) pl[q] *= inv;
      peaks[i] = find_peak(pl, n, opt_.subpixel);
    }
    return assemble(ps, base, deform, peaks, ex, ey, opt_, run, sum);
  });
  if (pairs_used) *pairs_used = used;
  return out;
}

void PivAnalyzer::fft_only(int w, int h, int last_pass_repeats) const {
  const int threads = resolve_threads(opt_.threads);
  const int passes = static_cast<int>(opt_.windows_px.size());
  for (int run = 0; run < passes + last_pass_repeats; ++run) {
    const int p = std::min(run, passes - 1);
    const WindowGrid g = make_grid(w, h, opt_.windows_px[static_cast<std::size_t>(p)], opt_.step_px(p));
    const int count = g.nx * g.ny;
    const std::size_t nn = static_cast<std::size_t>(g.n) * g.n;
    const auto plans = plans_ptr(g.n);
    std::atomic<int> next{0};
    run_workers(threads, [&](int t) {
      FftCorrelator corr(plans);
      std::vector<float> wa(nn, 0.0f), wb(nn, 0.0f), plane(nn);
      for (std::size_t k = 0; k < nn; ++k) {
        wa[k] = static_cast<float>((k * 7 + static_cast<std::size_t>(t)) % 13);
        wb[k] = static_cast<float>((k * 5) % 11);
      }
      for (int c; (c = next.fetch_add(kChunk)) < count;)
        for (int i = c; i < std::min(c + kChunk, count); ++i) corr.correlate(wa.data(), wb.data(), plane.data());
    });
  }
}

}  // namespace shakelab::piv
