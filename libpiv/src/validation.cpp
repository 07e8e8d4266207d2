// Outlier detection and replacement (normalised median tests, point tests) and
// the image-matching check. See field.hpp and validation.hpp.
#include "shakelab/piv/validation.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <string>
#include <thread>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <limits>
#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#endif
#include <cstdlib>

#include "shakelab/vision/error.hpp"
#include "worker_pool.hpp"

namespace shakelab::piv {

void ValidationOptions::validate() const {
  const auto bad = [](const std::string& field, double v, const std::string& rule) {
    throw Error("validation option " + field + " = " + std::to_string(v) + ": " + rule);
  };
  if (!(median_eps_px >= 0)) bad("median_eps_px", median_eps_px, "expected >= 0 px");
  if (!(median_threshold > 0)) bad("median_threshold", median_threshold, "expected > 0");
  if (cluster_radius < 0 || cluster_radius > 5) bad("cluster_radius", cluster_radius, "expected 0 (off) .. 5");
  if (!(cluster_threshold > 0)) bad("cluster_threshold", cluster_threshold, "expected > 0");
  if (!(min_peak_ratio >= 0)) bad("min_peak_ratio", min_peak_ratio, "expected >= 0 (0 = off)");
  if (!(min_correlation >= 0 && min_correlation < 1))
    bad("min_correlation", min_correlation, "expected in [0, 1)");
  if (!(max_displacement_px >= 0)) bad("max_displacement_px", max_displacement_px, "expected >= 0 (0 = off)");
  if (!(match_margin >= 0 && match_margin < 2)) bad("match_margin", match_margin, "expected in [0, 2) (0 = off)");
}

namespace {
// Runs work() on `threads` threads (the caller is one of them).
template <class Work>
void parallel(int threads, const Work& work) {
  if (threads <= 1) {
    work();
    return;
  }
  detail::run_on_workers(threads, [&work](int) { work(); });  // parked pool threads (worker_pool.hpp)
}

// Neighbourhoods hold at most (2 * 5 + 1)^2 - 1 = 120 values (cluster_radius <= 5).
constexpr int kMaxNeighbours = 120;

// Batcher's odd-even merge sort network for 2^k inputs (Knuth, TAOCP 3, 5.3.4):
// 19 comparators for 8, 191 for 32.
struct Network {
  int count = 0;
  std::uint8_t a[191], b[191];
  explicit Network(int n = 0) {
    for (int p = 1; p < n; p <<= 1)
      for (int k = p; k >= 1; k >>= 1)
        for (int j = k % p; j + k < n; j += 2 * k)
          for (int i = 0; i < k && i + j + k < n; ++i)
            if ((i + j) / (2 * p) == (i + j + k) / (2 * p)) {
              a[count] = static_cast<std::uint8_t>(i + j);
              b[count++] = static_cast<std::uint8_t>(i + j + k);
            }
  }
};

// Sorts u[0..n) and v[0..n) ascending, each on its own. Medians run several times
// per vector per pass on neighbourhoods of 8 (3x3) and 24 (5x5) values; an
// insertion sort there spends its time on mispredicted branches. Up to 32 values
// are sorted by a branch-free network, u and v in two lanes of one SSE register
// (min/max per lane): Batcher's network for 8 or 32 inputs with the inputs from n
// on taken as +inf, and then every comparator that touches such an input dropped
// (a finite value against +inf, or +inf against +inf, moves nothing: the kept
// comparators leave exactly the sorted n values; 24 inputs need 132 of the 191).
// The values are finite (valid vectors only), so every median is exactly what any
// other sort gives. Larger neighbourhoods (cluster_radius >= 3) use an insertion
// sort.
struct PrunedNetworks {
  Network net[33];
  PrunedNetworks() {
    const Network full8(8), full32(32);
    for (int n = 2; n <= 32; ++n) {
      const Network& full = n <= 8 ? full8 : full32;
      Network& p = net[n];
      for (int c = 0; c < full.count; ++c)
        if (full.b[c] < n) {
          p.a[p.count] = full.a[c];
          p.b[p.count++] = full.b[c];
        }
    }
  }
};

void sort_pair(float* u, float* v, int n) {
#if defined(__SSE2__)
  if (n <= 32) {
    static const PrunedNetworks nets;
    const Network& net = nets.net[n];
    __m128 x[32];
    for (int i = 0; i < n; ++i) x[i] = _mm_setr_ps(u[i], v[i], 0.0f, 0.0f);
    for (int c = 0; c < net.count; ++c) {
      const __m128 p = x[net.a[c]], q = x[net.b[c]];
      x[net.a[c]] = _mm_min_ps(p, q);
      x[net.b[c]] = _mm_max_ps(p, q);
    }
    alignas(16) float lanes[4];
    for (int i = 0; i < n; ++i) {
      _mm_store_ps(lanes, x[i]);
      u[i] = lanes[0];
      v[i] = lanes[1];
    }
    return;
  }
#endif
  for (float* w : {u, v})
    for (int i = 1; i < n; ++i) {
      const float t = w[i];
      int j = i;
      for (; j > 0 && w[j - 1] > t; --j) w[j] = w[j - 1];
      w[j] = t;
    }
}

// Median of v[0..n) sorted ascending (n >= 1), the mean of the middle two in double.
double median_sorted(const float* v, int n) {
  const int m = n / 2;
  return n % 2 == 1 ? v[m] : 0.5 * (static_cast<double>(v[m - 1]) + static_cast<double>(v[m]));
}

// Median of |s_k - m| for s[0..n) sorted ascending (m its median): merge of the two
// ascending runs m - s_k (k < p, read backwards) and s_k - m (k >= p). Same value
// as sorting the residuals. s[-1] = -inf and s[n] = +inf must be there as
// sentinels (residual +inf: never taken while the other run has values), so the
// walk has no bounds tests and its one data-dependent choice needs no branch.
double median_of_residuals(const float* s, int n, double m) {
  const int want = n / 2;
  int p = 0;
  for (int k = 0; k < n; ++k) p += s[k] < m;  // s is sorted: the first p lie below m
  int l = p - 1, r = p;                       // next on the left: s[l]; on the right: s[r]
  double prev = 0, cur = 0;
  for (int k = 0; k <= want; ++k) {
    prev = cur;
    const double left = std::abs(s[l] - m), right = std::abs(s[r] - m);
    const bool take_left = left <= right;
    cur = take_left ? left : right;
    l -= take_left;
    r += !take_left;
  }
  return n % 2 == 1 ? cur : 0.5 * (prev + cur);
}

// The u and v of the kValid neighbours within `radius` (self excluded) into nu, nv
// (kMaxNeighbours each); returns how many.
int gather_valid(const VectorField& f, int ix, int iy, int radius, float* nu, float* nv) {
  int n = 0;
  const int y0 = std::max(0, iy - radius), y1 = std::min(f.ny - 1, iy + radius);
  const int x0 = std::max(0, ix - radius), x1 = std::min(f.nx - 1, ix + radius);
  for (int jy = y0; jy <= y1; ++jy)
    for (int jx = x0; jx <= x1; ++jx) {
      if (jx == ix && jy == iy) continue;
      const std::size_t j = f.at(jx, jy);
      if (f.flag[j] != Flag::kValid) continue;
      nu[n] = f.u[j];
      nv[n++] = f.v[j];
    }
  return n;
}

// Median of the kValid neighbours within `radius` (self excluded); false if none.
bool neighbour_median(const VectorField& f, int ix, int iy, int radius, double& mu, double& mv) {
  float nu[kMaxNeighbours], nv[kMaxNeighbours];
  const int n = gather_valid(f, ix, iy, radius, nu, nv);
  if (n == 0) return false;
  sort_pair(nu, nv, n);
  mu = median_sorted(nu, n);
  mv = median_sorted(nv, n);
  return true;
}

// Normalised median residual of vector (ix, iy) against its kValid neighbours within
// `radius`: max over u and v of |u - u_med| / (r_med + eps). Negative when fewer than
// two neighbours (nothing to compare with).
double median_residual(const VectorField& f, int ix, int iy, int radius, double eps) {
  // Values in [1, n], sentinels at 0 and n + 1 (median_of_residuals).
  float su[kMaxNeighbours + 2], sv[kMaxNeighbours + 2];
  float* const nu = su + 1;
  float* const nv = sv + 1;
  const int n = gather_valid(f, ix, iy, radius, nu, nv);
  if (n < 2) return -1;
  sort_pair(nu, nv, n);
  su[0] = sv[0] = -std::numeric_limits<float>::infinity();
  nu[n] = nv[n] = std::numeric_limits<float>::infinity();
  const double mu = median_sorted(nu, n), mv = median_sorted(nv, n);
  // The residuals |x - median| of a sorted list are two sorted runs: their median by
  // merging, without a second sort.
  const double rmu = median_of_residuals(nu, n, mu), rmv = median_of_residuals(nv, n, mv);
  const std::size_t i = f.at(ix, iy);
  return std::max(std::abs(f.u[i] - mu) / (rmu + eps), std::abs(f.v[i] - mv) / (rmv + eps));
}

// median_residual of two vectors at once, (ix, iy) and (ix + 1, iy), for
// neighbourhoods of at most 32 values: the two u, v lists sorted together in the
// four lanes of one SSE register (the shorter list padded with +inf up to the
// longer, which sorts them to its end), then each vector's medians as above. The
// sorted values are those of sorting each list alone, so both results are exactly
// median_residual's. Returns false (nothing written) where it does not apply.
bool median_residual2(const VectorField& f, int ix, int iy, int radius, double eps, double& r0, double& r1) {
#if defined(__SSE2__)
  if (radius > 2) return false;  // 5x5 at most: <= 24 neighbours, within the networks
  constexpr float kInf = std::numeric_limits<float>::infinity();
  float su[2][kMaxNeighbours + 2], sv[2][kMaxNeighbours + 2];
  int n[2];
  for (int k = 0; k < 2; ++k) n[k] = gather_valid(f, ix + k, iy, radius, su[k] + 1, sv[k] + 1);
  const int m = std::max(n[0], n[1]);
  if (m > 32) return false;
  for (int k = 0; k < 2; ++k)
    for (int q = n[k]; q < m; ++q) su[k][q + 1] = sv[k][q + 1] = kInf;
  {
    static const PrunedNetworks nets;
    const Network& net = nets.net[m];
    __m128 x[32];
    for (int q = 0; q < m; ++q) x[q] = _mm_setr_ps(su[0][q + 1], sv[0][q + 1], su[1][q + 1], sv[1][q + 1]);
    for (int c = 0; c < net.count; ++c) {
      const __m128 p = x[net.a[c]], qv = x[net.b[c]];
      x[net.a[c]] = _mm_min_ps(p, qv);
      x[net.b[c]] = _mm_max_ps(p, qv);
    }
    alignas(16) float lanes[4];
    for (int q = 0; q < m; ++q) {
      _mm_store_ps(lanes, x[q]);
      su[0][q + 1] = lanes[0];
      sv[0][q + 1] = lanes[1];
      su[1][q + 1] = lanes[2];
      sv[1][q + 1] = lanes[3];
    }
  }
  double* out[2] = {&r0, &r1};
  for (int k = 0; k < 2; ++k) {
    if (n[k] < 2) {
      *out[k] = -1;
      continue;
    }
    float* const nu = su[k] + 1;
    float* const nv = sv[k] + 1;
    su[k][0] = sv[k][0] = -kInf;
    nu[n[k]] = nv[n[k]] = kInf;
    const double mu = median_sorted(nu, n[k]), mv = median_sorted(nv, n[k]);
    const double rmu = median_of_residuals(nu, n[k], mu), rmv = median_of_residuals(nv, n[k], mv);
    const std::size_t i = f.at(ix + k, iy);
    *out[k] = std::max(std::abs(f.u[i] - mu) / (rmu + eps), std::abs(f.v[i] - mv) / (rmv + eps));
  }
  return true;
#else
  (void)f, (void)ix, (void)iy, (void)radius, (void)eps, (void)r0, (void)r1;
  return false;
#endif
}

#if defined(__GNUC__) && defined(__x86_64__)
#define SHAKELAB_PIV_MEDIAN4 1
// median_residual of four vectors at once, (ix .. ix + 3, iy), when all four and
// every vector of their neighbourhoods (3x3 or 5x5 each) are kValid and inside the
// grid: the interior of a clean field, where nearly all the tests are. Then each of
// the four lists holds exactly N = 8 or 24 values, and neighbour q of the four
// vectors sits at the same offset from each: one 4-float load gives its u for the
// four vectors, one more its v (no gathering). The eight lists (u and v of four
// vectors, eight float lanes) are sorted by a branch-free network whose comparators
// are compile-time indices (unrolled, the values stay in registers); the medians of
// the residuals are taken without a merge walk: for values sorted ascending and m
// their median, the K-th smallest |s_q - m| is min over j of max(|s_j - m|,
// |s_{j+K-1} - m|) (|s - m| is V-shaped in s, so the K smallest residuals are K
// consecutive sorted values and the largest of a run is at one of its ends), every
// index fixed, in four double lanes. Every value is computed as median_residual
// computes it (the same sorted floats, the same double medians, residuals and
// quotients: min and max choose, they do not round), so the results are identical.
template <int N>
struct FixedNetwork {
  int count = 0;
  std::uint8_t a[191] = {}, b[191] = {};
  constexpr FixedNetwork() {
    const int full = N <= 8 ? 8 : 32;
    for (int p = 1; p < full; p <<= 1)
      for (int k = p; k >= 1; k >>= 1)
        for (int j = k % p; j + k < full; j += 2 * k)
          for (int i = 0; i < k && i + j + k < full; ++i)
            if ((i + j) / (2 * p) == (i + j + k) / (2 * p) && i + j + k < N) {  // pruned as PrunedNetworks
              a[count] = static_cast<std::uint8_t>(i + j);
              b[count++] = static_cast<std::uint8_t>(i + j + k);
            }
  }
};

template <int N>
__attribute__((target("avx2"))) inline void sort8_lanes(__m256* x) {
  static constexpr FixedNetwork<N> net{};
#pragma GCC unroll 200
  for (int c = 0; c < net.count; ++c) {
    const __m256 p = x[net.a[c]], q = x[net.b[c]];
    x[net.a[c]] = _mm256_min_ps(p, q);
    x[net.b[c]] = _mm256_max_ps(p, q);
  }
}

// K-th smallest (1-based) of r[0..N) for r the residuals of a sorted list (above).
template <int N, int K>
__attribute__((target("avx2"))) inline __m256d kth_residual(const __m256d* r) {
  __m256d best = _mm256_max_pd(r[0], r[K - 1]);
#pragma GCC unroll 32
  for (int j = 1; j + K - 1 < N; ++j) best = _mm256_min_pd(best, _mm256_max_pd(r[j], r[j + K - 1]));
  return best;
}

template <int R>
__attribute__((target("avx2"))) void median_residual4_fixed(const VectorField& f, int ix, int iy, double eps,
                                                            double* out) {
  constexpr int kSide = 2 * R + 1, N = kSide * kSide - 1;
  __m256 x[N];
  int q = 0;
  for (int dy = -R; dy <= R; ++dy)
    for (int dx = -R; dx <= R; ++dx) {
      if (!dx && !dy) continue;
      const std::size_t j = f.at(ix + dx, iy + dy);
      x[q++] = _mm256_set_m128(_mm_loadu_ps(f.v.data() + j), _mm_loadu_ps(f.u.data() + j));
    }
  sort8_lanes<N>(x);
  // Lanes 0-3: u of the four vectors; 4-7: v. Medians (N even): the mean of the
  // middle two, in double, as median_sorted.
  const __m256d half = _mm256_set1_pd(0.5);
  const __m256d mu = _mm256_mul_pd(half, _mm256_add_pd(_mm256_cvtps_pd(_mm256_castps256_ps128(x[N / 2 - 1])),
                                                       _mm256_cvtps_pd(_mm256_castps256_ps128(x[N / 2]))));
  const __m256d mv = _mm256_mul_pd(half, _mm256_add_pd(_mm256_cvtps_pd(_mm256_extractf128_ps(x[N / 2 - 1], 1)),
                                                       _mm256_cvtps_pd(_mm256_extractf128_ps(x[N / 2], 1))));
  const __m256d sign = _mm256_set1_pd(-0.0);
  __m256d ru[N], rv[N];
  for (int k = 0; k < N; ++k) {
    ru[k] = _mm256_andnot_pd(sign, _mm256_sub_pd(_mm256_cvtps_pd(_mm256_castps256_ps128(x[k])), mu));
    rv[k] = _mm256_andnot_pd(sign, _mm256_sub_pd(_mm256_cvtps_pd(_mm256_extractf128_ps(x[k], 1)), mv));
  }
  // Median of the residuals (N even): the mean of the N/2-th and (N/2 + 1)-th smallest.
  const __m256d rmu = _mm256_mul_pd(half, _mm256_add_pd(kth_residual<N, N / 2>(ru), kth_residual<N, N / 2 + 1>(ru)));
  const __m256d rmv = _mm256_mul_pd(half, _mm256_add_pd(kth_residual<N, N / 2>(rv), kth_residual<N, N / 2 + 1>(rv)));
  const std::size_t i = f.at(ix, iy);
  const __m256d e = _mm256_set1_pd(eps);
  const __m256d qu = _mm256_div_pd(_mm256_andnot_pd(sign, _mm256_sub_pd(_mm256_cvtps_pd(_mm_loadu_ps(f.u.data() + i)), mu)),
                                   _mm256_add_pd(rmu, e));
  const __m256d qv = _mm256_div_pd(_mm256_andnot_pd(sign, _mm256_sub_pd(_mm256_cvtps_pd(_mm_loadu_ps(f.v.data() + i)), mv)),
                                   _mm256_add_pd(rmv, e));
  alignas(32) double a[4], b[4];
  _mm256_store_pd(a, qu);
  _mm256_store_pd(b, qv);
  for (int k = 0; k < 4; ++k) out[k] = std::max(a[k], b[k]);
}

bool median_has_avx2() {
  static const bool yes = !std::getenv("SHAKELAB_NO_AVX2") && __builtin_cpu_supports("avx2");
  return yes;
}

// Whether (ix .. ix + 3, iy) and their radius-R neighbourhoods are all kValid and
// inside the grid (and the four are to be tested).
bool block_valid(const VectorField& f, const std::vector<std::uint8_t>& suspect, int ix, int iy, int radius) {
  if (ix - radius < 0 || ix + 3 + radius >= f.nx || iy - radius < 0 || iy + radius >= f.ny) return false;
  const std::size_t i = f.at(ix, iy);
  if (!(suspect[i] && suspect[i + 1] && suspect[i + 2] && suspect[i + 3])) return false;
  for (int jy = iy - radius; jy <= iy + radius; ++jy) {
    const Flag* fl = f.flag.data() + f.at(ix - radius, jy);
    for (int k = 0; k < 4 + 2 * radius; ++k)
      if (fl[k] != Flag::kValid) return false;
  }
  return true;
}

// median_residual of (ix .. ix + 3, iy) into out[0..4) where the fast path applies.
bool median_residual4(const VectorField& f, const std::vector<std::uint8_t>& suspect, int ix, int iy, int radius,
                      double eps, double* out) {
  if ((radius != 1 && radius != 2) || !median_has_avx2() || !block_valid(f, suspect, ix, iy, radius)) return false;
  if (radius == 1)
    median_residual4_fixed<1>(f, ix, iy, eps, out);
  else
    median_residual4_fixed<2>(f, ix, iy, eps, out);
  return true;
}
#endif

void reject(VectorField& f, std::size_t i) {
  f.flag[i] = Flag::kInvalid;
  f.u[i] = f.v[i] = 0;
}

// One normalised median test over `radius`. Iterative: each round rejects, among
// the failing vectors, those whose residual is the largest of the failing ones
// within `radius` (a neighbourhood loses its worst vector first) and re-tests the
// other failing ones without it. Only vectors that failed the first round can be
// rejected later: a vector that passed with all its neighbours present is never
// re-judged against a neighbourhood with holes (in a strong gradient a one-sided
// neighbourhood shifts the median by a grid step's change and would reject right
// vectors in a cascade; measured: shear 0.1 px/px, RMS 0.024 -> 0.6 px). One sweep
// otherwise. Returns the number rejected.
std::size_t median_pass(VectorField& f, int radius, double threshold, double eps, bool iterative, int threads) {
  std::vector<double> res(f.size(), -1.0);
  std::vector<std::uint8_t> suspect(f.size(), 0);
  for (std::size_t i = 0; i < f.size(); ++i) suspect[i] = f.flag[i] == Flag::kValid;
  std::size_t rejected = 0;
  // A round rejects at least one vector, so this ends; the cap only bounds the
  // cost on pathological fields.
  for (int round = 0; round < 1000; ++round) {
    // The residuals of a round read the field as the previous round left it and
    // write only their own entries: rows are shared among the threads (in the first
    // round every valid vector is tested; later rounds only the few suspects, on
    // one thread).
    const auto rows = [&](int y_begin, int y_end) {
      for (int iy = y_begin; iy < y_end; ++iy)
        for (int ix = 0; ix < f.nx; ++ix) {
          const std::size_t i = f.at(ix, iy);
          const bool test = suspect[i] && f.flag[i] == Flag::kValid;
#ifdef SHAKELAB_PIV_MEDIAN4
          // Four in a row with full neighbourhoods: all at once (same values).
          if (test && median_residual4(f, suspect, ix, iy, radius, eps, res.data() + i)) {
            for (int k = 0; k < 4; ++k) suspect[i + k] = res[i + k] > threshold;
            ix += 3;
            continue;
          }
#endif
          // Two neighbours to test in a row: both at once (same values).
          if (test && ix + 1 < f.nx && suspect[i + 1] && f.flag[i + 1] == Flag::kValid &&
              median_residual2(f, ix, iy, radius, eps, res[i], res[i + 1])) {
            suspect[i] = res[i] > threshold;
            suspect[i + 1] = res[i + 1] > threshold;
            ++ix;
            continue;
          }
          res[i] = test ? median_residual(f, ix, iy, radius, eps) : -1.0;
          suspect[i] = res[i] > threshold;
        }
    };
    if (round == 0 && threads > 1 && f.size() >= 1024) {
      std::atomic<int> next{0};
      constexpr int kRows = 4;
      parallel(threads, [&] {
        for (int y; (y = next.fetch_add(kRows)) < f.ny;) rows(y, std::min(f.ny, y + kRows));
      });
    } else {
      rows(0, f.ny);
    }
    bool any = false;
    for (std::size_t i = 0; i < f.size(); ++i) any = any || suspect[i];
    if (!any) break;
    std::vector<std::size_t> out;
    for (int iy = 0; iy < f.ny; ++iy)
      for (int ix = 0; ix < f.nx; ++ix) {
        const std::size_t i = f.at(ix, iy);
        if (!suspect[i]) continue;
        bool worst = true;
        if (iterative)
          for (int dy = -radius; dy <= radius && worst; ++dy)
            for (int dx = -radius; dx <= radius; ++dx) {
              const int jx = ix + dx, jy = iy + dy;
              if ((!dx && !dy) || jx < 0 || jy < 0 || jx >= f.nx || jy >= f.ny) continue;
              const std::size_t j = f.at(jx, jy);
              // Ties go to the first in scan order, so exactly one of two equal ones goes.
              if (res[j] > res[i] || (res[j] == res[i] && j < i)) {
                worst = false;
                break;
              }
            }
        if (worst) out.push_back(i);
      }
    for (std::size_t i : out) reject(f, i), suspect[i] = 0;
    rejected += out.size();
    if (!iterative) break;
  }
  return rejected;
}
}  // namespace

std::size_t detect_outliers(VectorField& f, const ValidationOptions& opt, int threads) {
  threads = std::max(1, threads);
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
      reject(f, i);
      ++rejected;
    }
  }
  if (!opt.median_test) return rejected;
  rejected += median_pass(f, 1, opt.median_threshold, opt.median_eps_px, opt.median_iterative, threads);
  if (opt.cluster_radius > 0)
    rejected += median_pass(f, opt.cluster_radius, opt.cluster_threshold, opt.median_eps_px, opt.median_iterative, threads);
  return rejected;
}

void replace_outliers(VectorField& f, const ValidationOptions&) {
  std::vector<Flag> flags = f.flag;
  std::vector<float> u = f.u, v = f.v;
  for (int iy = 0; iy < f.ny; ++iy)
    for (int ix = 0; ix < f.nx; ++ix) {
      const std::size_t i = f.at(ix, iy);
      if (f.flag[i] != Flag::kInvalid) continue;
      double mu, mv;
      if (!neighbour_median(f, ix, iy, 1, mu, mv)) continue;
      u[i] = static_cast<float>(mu);
      v[i] = static_cast<float>(mv);
      flags[i] = Flag::kReplaced;
    }
  f.flag = std::move(flags);
  f.u = std::move(u);
  f.v = std::move(v);
}

namespace {
inline void keys_weights(double t, double* c) {
  const double t2 = t * t, t3 = t2 * t;
  c[0] = -0.5 * t3 + t2 - 0.5 * t;
  c[1] = 1.5 * t3 - 2.5 * t2 + 1.0;
  c[2] = -1.5 * t3 + 2.0 * t2 + 0.5 * t;
  c[3] = 0.5 * t3 - 0.5 * t2;
}

// n x n samples of img at pixel centres of the window centred at (xc, yc), shifted
// by (sx, sy): one fractional offset for the whole window, so the 4x4 weights are
// computed once and the interpolation is separable: 4 taps along each row of the
// n + 3 rows needed, then 4 down the columns (8 multiply-adds per sample instead of
// 16; the sums are formed in the same order as the 4x4 loop, so the values are the
// same).
// Built twice, for AVX2 (four doubles per operation instead of two) and for baseline
// x86-64, chosen at load time (GCC function multi-versioning). AVX2 without FMA:
// the same multiplies and adds in the same order, so the same values either way.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
void sample_window(const vision::Image<float>& img, double xc, double yc, double sx, double sy, int n, double* out) {
  const double x0 = xc - 0.5 * n + 0.5 + sx - 0.5, y0 = yc - 0.5 * n + 0.5 + sy - 0.5;  // pixel-centre -> index
  const double fx = std::floor(x0), fy = std::floor(y0);
  double wx[4], wy[4];
  keys_weights(x0 - fx, wx);
  keys_weights(y0 - fy, wy);
  const int ix0 = static_cast<int>(fx) - 1, iy0 = static_cast<int>(fy) - 1;
  const int w = img.width(), h = img.height();
  thread_local std::vector<double> rows;
  rows.resize(static_cast<std::size_t>(n + 3) * static_cast<std::size_t>(n));
  const bool inside_x = ix0 >= 0 && ix0 + n + 2 < w;
  for (int j = 0; j < n + 3; ++j) {
    const float* r = img.row(std::clamp(iy0 + j, 0, h - 1));
    double* t = rows.data() + static_cast<std::ptrdiff_t>(j) * n;
    if (inside_x) {
      const float* s = r + ix0;
      for (int i = 0; i < n; ++i) t[i] = wx[0] * s[i] + wx[1] * s[i + 1] + wx[2] * s[i + 2] + wx[3] * s[i + 3];
    } else {
      for (int i = 0; i < n; ++i) {
        double rs = 0;
        for (int p = 0; p < 4; ++p) rs += wx[p] * r[std::clamp(ix0 + i + p, 0, w - 1)];
        t[i] = rs;
      }
    }
  }
  for (int j = 0; j < n; ++j) {
    const double* t0 = rows.data() + static_cast<std::ptrdiff_t>(j) * n;
    for (int i = 0; i < n; ++i)
      out[j * n + i] = wy[0] * t0[i] + wy[1] * t0[i + n] + wy[2] * t0[i + 2 * n] + wy[3] * t0[i + 3 * n];
  }
}

// ZNCC of two sampled windows (mean removed first: a flat window gives exactly 0).
// Every sum in four interleaved partial sums (independent chains: a single double
// chain waited on the add latency at every element), combined in a fixed order.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
double zncc_of(const double* wa, const double* wb, std::size_t count) {
  constexpr std::size_t kLanes = 4;
  double sa[kLanes] = {}, sb[kLanes] = {};
  std::size_t k = 0;
  for (; k + kLanes <= count; k += kLanes)
    for (std::size_t l = 0; l < kLanes; ++l) sa[l] += wa[k + l], sb[l] += wb[k + l];
  double ma = (sa[0] + sa[1]) + (sa[2] + sa[3]), mb = (sb[0] + sb[1]) + (sb[2] + sb[3]);
  for (std::size_t j = k; j < count; ++j) ma += wa[j], mb += wb[j];
  ma /= static_cast<double>(count);
  mb /= static_cast<double>(count);
  double sab[kLanes] = {}, saa[kLanes] = {}, sbb[kLanes] = {};
  for (k = 0; k + kLanes <= count; k += kLanes)
    for (std::size_t l = 0; l < kLanes; ++l) {
      const double p = wa[k + l] - ma, q = wb[k + l] - mb;
      sab[l] += p * q;
      saa[l] += p * p;
      sbb[l] += q * q;
    }
  double ab = (sab[0] + sab[1]) + (sab[2] + sab[3]), aa = (saa[0] + saa[1]) + (saa[2] + saa[3]),
         bb = (sbb[0] + sbb[1]) + (sbb[2] + sbb[3]);
  for (std::size_t j = k; j < count; ++j) {
    const double p = wa[j] - ma, q = wb[j] - mb;
    ab += p * q;
    aa += p * p;
    bb += q * q;
  }
  if (!(aa > 0 && bb > 0)) return 0;
  return ab / std::sqrt(aa * bb);
}

// The same ZNCC in float, for the image-matching check's first question only (is
// the vector's own match within the margin of perfect?). Same sampling positions
// and weights as sample_window, rounded to float; eight float lanes per operation in
// the AVX2 clone (the double version has four). Its error against window_zncc is a
// few 1e-6 (tested: PivMatch.FastZnccAgreesWithTheDefinition); the check only
// trusts it farther than kFastGuard from the threshold and asks the double version
// otherwise, so every decision is the one window_zncc makes.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
void sample_window_float(const vision::Image<float>& img, double xc, double yc, double sx, double sy, int n, float* rows,
                         float* out) {
  const double x0 = xc - 0.5 * n + 0.5 + sx - 0.5, y0 = yc - 0.5 * n + 0.5 + sy - 0.5;
  const double fx = std::floor(x0), fy = std::floor(y0);
  double wxd[4], wyd[4];
  keys_weights(x0 - fx, wxd);
  keys_weights(y0 - fy, wyd);
  const float wx0 = static_cast<float>(wxd[0]), wx1 = static_cast<float>(wxd[1]), wx2 = static_cast<float>(wxd[2]),
              wx3 = static_cast<float>(wxd[3]);
  const float wy0 = static_cast<float>(wyd[0]), wy1 = static_cast<float>(wyd[1]), wy2 = static_cast<float>(wyd[2]),
              wy3 = static_cast<float>(wyd[3]);
  const int ix0 = static_cast<int>(fx) - 1, iy0 = static_cast<int>(fy) - 1;
  const int w = img.width(), h = img.height();
  const bool inside_x = ix0 >= 0 && ix0 + n + 2 < w;
  for (int j = 0; j < n + 3; ++j) {
    const float* r = img.row(std::clamp(iy0 + j, 0, h - 1));
    float* __restrict t = rows + static_cast<std::ptrdiff_t>(j) * n;
    if (inside_x) {
      const float* __restrict s = r + ix0;
      for (int i = 0; i < n; ++i) t[i] = wx0 * s[i] + wx1 * s[i + 1] + wx2 * s[i + 2] + wx3 * s[i + 3];
    } else {
      for (int i = 0; i < n; ++i)
        t[i] = wx0 * r[std::clamp(ix0 + i, 0, w - 1)] + wx1 * r[std::clamp(ix0 + i + 1, 0, w - 1)] +
               wx2 * r[std::clamp(ix0 + i + 2, 0, w - 1)] + wx3 * r[std::clamp(ix0 + i + 3, 0, w - 1)];
    }
  }
  for (int j = 0; j < n; ++j) {
    const float* __restrict t0 = rows + static_cast<std::ptrdiff_t>(j) * n;
    float* __restrict o = out + static_cast<std::ptrdiff_t>(j) * n;
    for (int i = 0; i < n; ++i) o[i] = wy0 * t0[i] + wy1 * t0[i + n] + wy2 * t0[i + 2 * n] + wy3 * t0[i + 3 * n];
  }
}

#if defined(__GNUC__) && defined(__x86_64__)
#define SHAKELAB_PIV_SAMPLE_FMA 1
// sample_window_float for n a multiple of 8 and a footprint inside the image, eight
// samples per AVX2 + FMA operation (fused multiply-adds: within a float rounding of
// the plain version; the check's guard band is 1e-3, its worst error ~1e-6, tested
// by ImageMatch.FastZnccAgreesWithTheDefinition). Returns false where it does not
// apply (the caller then takes the generic path).
__attribute__((target("avx2,fma"))) bool sample_window_float_fma(const vision::Image<float>& img, double xc, double yc,
                                                                 double sx, double sy, int n, float* rows, float* out) {
  if (n % 8 != 0) return false;
  const double x0 = xc - 0.5 * n + 0.5 + sx - 0.5, y0 = yc - 0.5 * n + 0.5 + sy - 0.5;
  const double fx = std::floor(x0), fy = std::floor(y0);
  const int ix0 = static_cast<int>(fx) - 1, iy0 = static_cast<int>(fy) - 1;
  if (!(ix0 >= 0 && ix0 + n + 2 < img.width() && iy0 >= 0 && iy0 + n + 2 < img.height())) return false;
  double wxd[4], wyd[4];
  keys_weights(x0 - fx, wxd);
  keys_weights(y0 - fy, wyd);
  const __m256 wx0 = _mm256_set1_ps(static_cast<float>(wxd[0])), wx1 = _mm256_set1_ps(static_cast<float>(wxd[1])),
               wx2 = _mm256_set1_ps(static_cast<float>(wxd[2])), wx3 = _mm256_set1_ps(static_cast<float>(wxd[3]));
  const __m256 wy0 = _mm256_set1_ps(static_cast<float>(wyd[0])), wy1 = _mm256_set1_ps(static_cast<float>(wyd[1])),
               wy2 = _mm256_set1_ps(static_cast<float>(wyd[2])), wy3 = _mm256_set1_ps(static_cast<float>(wyd[3]));
  for (int j = 0; j < n + 3; ++j) {
    const float* s = img.row(iy0 + j) + ix0;
    float* t = rows + static_cast<std::ptrdiff_t>(j) * n;
    for (int i = 0; i < n; i += 8) {
      __m256 acc = _mm256_mul_ps(wx0, _mm256_loadu_ps(s + i));
      acc = _mm256_fmadd_ps(wx1, _mm256_loadu_ps(s + i + 1), acc);
      acc = _mm256_fmadd_ps(wx2, _mm256_loadu_ps(s + i + 2), acc);
      acc = _mm256_fmadd_ps(wx3, _mm256_loadu_ps(s + i + 3), acc);
      _mm256_storeu_ps(t + i, acc);
    }
  }
  for (int j = 0; j < n; ++j) {
    const float* t0 = rows + static_cast<std::ptrdiff_t>(j) * n;
    float* o = out + static_cast<std::ptrdiff_t>(j) * n;
    for (int i = 0; i < n; i += 8) {
      __m256 acc = _mm256_mul_ps(wy0, _mm256_loadu_ps(t0 + i));
      acc = _mm256_fmadd_ps(wy1, _mm256_loadu_ps(t0 + i + n), acc);
      acc = _mm256_fmadd_ps(wy2, _mm256_loadu_ps(t0 + i + 2 * n), acc);
      acc = _mm256_fmadd_ps(wy3, _mm256_loadu_ps(t0 + i + 3 * n), acc);
      _mm256_storeu_ps(o + i, acc);
    }
  }
  return true;
}

bool sample_has_fma() {
  static const bool yes = !std::getenv("SHAKELAB_NO_AVX2") && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return yes;
}
#endif

// sample_window_float, by the fused path where it applies.
void sample_window_fast(const vision::Image<float>& img, double xc, double yc, double sx, double sy, int n, float* rows,
                        float* out) {
#ifdef SHAKELAB_PIV_SAMPLE_FMA
  if (sample_has_fma() && sample_window_float_fma(img, xc, yc, sx, sy, n, rows, out)) return;
#endif
  sample_window_float(img, xc, yc, sx, sy, n, rows, out);
}

// ZNCC of two float windows: means first, then the centred sums, each in eight
// partial sums (float sums of <= 64^2 values in [0, 1]: relative error ~1e-6).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
double zncc_float(const float* wa, const float* wb, std::size_t count) {
  typedef float V8 __attribute__((vector_size(32)));
  constexpr std::size_t kLanes = 8;
  const std::size_t full = count - count % kLanes;
  V8 sa = {}, sb = {};
  for (std::size_t k = 0; k < full; k += kLanes) {
    V8 x, y;
    std::memcpy(&x, wa + k, sizeof x);
    std::memcpy(&y, wb + k, sizeof y);
    sa += x;
    sb += y;
  }
  double ma = 0, mb = 0;
  for (std::size_t l = 0; l < kLanes; ++l) ma += sa[l], mb += sb[l];
  for (std::size_t k = full; k < count; ++k) ma += wa[k], mb += wb[k];
  ma /= static_cast<double>(count);
  mb /= static_cast<double>(count);
  const float fa = static_cast<float>(ma), fb = static_cast<float>(mb);
  const V8 va = {fa, fa, fa, fa, fa, fa, fa, fa}, vb = {fb, fb, fb, fb, fb, fb, fb, fb};
  V8 sab = {}, saa = {}, sbb = {};
  for (std::size_t k = 0; k < full; k += kLanes) {
    V8 x, y;
    std::memcpy(&x, wa + k, sizeof x);
    std::memcpy(&y, wb + k, sizeof y);
    const V8 p = x - va, q = y - vb;
    sab += p * q;
    saa += p * p;
    sbb += q * q;
  }
  double ab = 0, aa = 0, bb = 0;
  for (std::size_t l = 0; l < kLanes; ++l) ab += sab[l], aa += saa[l], bb += sbb[l];
  for (std::size_t k = full; k < count; ++k) {
    const double p = wa[k] - fa, q = wb[k] - fb;
    ab += p * q;
    aa += p * p;
    bb += q * q;
  }
  if (!(aa > 0 && bb > 0)) return 0;
  return ab / std::sqrt(aa * bb);
}

}  // namespace

double window_zncc_float(const vision::Image<float>& a, const vision::Image<float>& b, double x, double y, double u,
                         double v, int n) {
  thread_local std::vector<float> rows, wa, wb;
  rows.resize(static_cast<std::size_t>(n + 3) * static_cast<std::size_t>(n));
  wa.resize(static_cast<std::size_t>(n) * n);
  wb.resize(wa.size());
  sample_window_fast(a, x, y, -0.5 * u, -0.5 * v, n, rows.data(), wa.data());
  sample_window_fast(b, x, y, +0.5 * u, +0.5 * v, n, rows.data(), wb.data());
  return zncc_float(wa.data(), wb.data(), wa.size());
}

namespace {
// Distance from the threshold beyond which the float ZNCC's answer is trusted: 100x
// its measured worst error against the double one.
constexpr double kFastGuard = 1e-3;
}  // namespace

double window_zncc(const vision::Image<float>& a, const vision::Image<float>& b, double x, double y, double u,
                   double v, int n) {
  // Per-thread buffers: this runs for every vector of every pair.
  thread_local std::vector<double> wa, wb;
  wa.resize(static_cast<std::size_t>(n) * n);
  wb.resize(wa.size());
  sample_window(a, x, y, -0.5 * u, -0.5 * v, n, wa.data());
  sample_window(b, x, y, +0.5 * u, +0.5 * v, n, wb.data());
  return zncc_of(wa.data(), wb.data(), wa.size());
}

MatchSummary image_match_check(const vision::Image<float>& a, const vision::Image<float>& b, VectorField& f,
                               const MatchCandidates& cand, const ValidationOptions& opt, int threads) {
  MatchSummary sum;
  if (!(opt.match_margin > 0) || f.size() == 0) return sum;
  const int n = f.window_px;
  // Whether some candidate beats vector i's current value by more than the margin.
  const auto beaten = [&](std::size_t i) {
    const int ix = static_cast<int>(i % static_cast<std::size_t>(f.nx)), iy = static_cast<int>(i / static_cast<std::size_t>(f.nx));
    const double u0 = f.u[i], v0 = f.v[i];
    const double xc = f.x_px[static_cast<std::size_t>(ix)], yc = f.y_px[static_cast<std::size_t>(iy)];
    // ZNCC <= 1: nothing can beat a vector that matches within the margin of perfect
    // (exact shortcut; most vectors of a clean pair take it). Asked of the float
    // ZNCC first, of the double one when the float one is near the threshold or below.
    const double fast = window_zncc_float(a, b, xc, yc, u0, v0, n);
    if (fast >= 1 - opt.match_margin + kFastGuard) return false;
    const double own = window_zncc(a, b, xc, yc, u0, v0, n);
    if (own >= 1 - opt.match_margin) return false;
    std::vector<std::pair<double, double>> c;
    if (cand.lazy && cand.per_vector > 0) {
      std::vector<float> lu(static_cast<std::size_t>(cand.per_vector)), lv(lu.size());
      cand.lazy(cand.lazy_context, i, lu.data(), lv.data());
      for (std::size_t k = 0; k < lu.size(); ++k)
        if (std::isfinite(lu[k]) && std::isfinite(lv[k])) c.emplace_back(lu[k], lv[k]);
    } else {
      for (int k = 0; k < cand.per_vector; ++k) {
        const std::size_t q = i * static_cast<std::size_t>(cand.per_vector) + static_cast<std::size_t>(k);
        if (q < cand.u.size() && std::isfinite(cand.u[q]) && std::isfinite(cand.v[q])) c.emplace_back(cand.u[q], cand.v[q]);
      }
    }
    double mu, mv;
    if (neighbour_median(f, ix, iy, 1, mu, mv)) c.emplace_back(mu, mv);
    if (neighbour_median(f, ix, iy, 2, mu, mv)) c.emplace_back(mu, mv);
    c.emplace_back(0.0, 0.0);
    for (const auto& [cu, cv] : c) {
      if (std::hypot(cu - u0, cv - v0) < 0.5) continue;
      const double z = window_zncc(a, b, xc, yc, cu, cv, n);
      if (z > own + opt.match_margin) return true;
    }
    return false;
  };
  const auto sweep = [&](Flag which, std::vector<std::uint8_t>& out) {
    out.assign(f.size(), 0);
    std::atomic<std::size_t> next{0};
    parallel(std::max(1, threads), [&] {
      for (std::size_t i; (i = next.fetch_add(1)) < f.size();)
        if (f.flag[i] == which) out[i] = beaten(i) ? 1 : 0;
    });
  };
  sum.checked = f.count(Flag::kValid) + f.count(Flag::kReplaced);
  std::vector<std::uint8_t> bad;
  // Replaced vectors of the earlier validation are re-made from the surviving
  // valid ones below, so they are turned back into invalid first.
  for (std::size_t i = 0; i < f.size(); ++i)
    if (f.flag[i] == Flag::kReplaced) reject(f, i);
  sweep(Flag::kValid, bad);
  for (std::size_t i = 0; i < f.size(); ++i)
    if (bad[i]) reject(f, i), ++sum.rejected_valid;
  replace_outliers(f, opt);
  sweep(Flag::kReplaced, bad);
  for (std::size_t i = 0; i < f.size(); ++i)
    if (bad[i]) reject(f, i), ++sum.rejected_replaced;
  return sum;
}

}  // namespace shakelab::piv
