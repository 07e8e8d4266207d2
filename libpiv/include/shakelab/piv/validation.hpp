#pragma once
// Validation beyond the median tests (those are declared with ValidationOptions in
// field.hpp; both live in libpiv/src/validation.cpp): the image-matching check.
//
// A coherent group of wrong vectors (a static bright spot, a patch of low seeding,
// a predictor that locked onto a wrong peak) agrees with itself, so neighbourhood
// tests can pass it; the images themselves do not. For each vector the two images
// are shifted by -d/2 and +d/2 around its window centre and compared by
// zero-normalised correlation (ZNCC); the same is done for candidate displacements
// that the analysis had at hand. A vector that a candidate beats by more than
// match_margin is not reported as a value.
#include <cstddef>
#include <vector>

#include "shakelab/piv/field.hpp"
#include "shakelab/vision/image.hpp"

namespace shakelab::piv {

// ZNCC of the n x n windows centred at (x_px, y_px) (continuous coordinates) of
// image a shifted by -d/2 and image b shifted by +d/2, d = (u_px, v_px); Keys
// bicubic sampling (a = -0.5), borders replicated. In [-1, 1]; 0 when either
// window has no variance.
double window_zncc(const vision::Image<float>& a, const vision::Image<float>& b, double x_px, double y_px,
                   double u_px, double v_px, int n);

// The same in float (eight lanes under AVX2): within a few 1e-6 of window_zncc. The
// image-matching check uses it to skip the double computation where the answer is
// clear.
double window_zncc_float(const vision::Image<float>& a, const vision::Image<float>& b, double x_px, double y_px,
                         double u_px, double v_px, int n);

// Candidate displacements per vector, `per_vector` of them for vector i at
// [i * per_vector, (i + 1) * per_vector); NaN = no candidate.
struct MatchCandidates {
  int per_vector = 0;
  std::vector<float> u, v;
  // Or, when `lazy` is set, computed on demand: lazy(lazy_context, i, u, v) writes
  // vector i's per_vector candidates (NaN = none) into u and v (the check asks only for
  // the few vectors its first question does not clear, so the analysis need not find
  // them for all). Called from the check's worker threads at once: must be
  // thread-safe. (A plain function pointer and context: no std::function to copy.)
  void (*lazy)(const void* context, std::size_t i, float* u, float* v) = nullptr;
  const void* lazy_context = nullptr;
};

struct MatchSummary {
  std::size_t checked = 0;            // valid and replaced vectors examined
  std::size_t rejected_valid = 0;     // valid vectors rejected (then replaced or left invalid)
  std::size_t rejected_replaced = 0;  // replaced vectors left invalid
};

// The check (no-op when opt.match_margin == 0). Candidates per vector: those
// given, the medians of the valid 3x3 and 5x5 neighbours, and zero (static
// structures); a candidate within 0.5 px of the vector is the vector itself and is
// skipped. Order: (1) valid vectors that a candidate beats by more than the
// margin become kInvalid; (2) replace_outliers; (3) replaced vectors that a
// candidate beats by more than the margin become kInvalid (u = v = 0).
// Pure; runs `threads` threads (>= 1).
MatchSummary image_match_check(const vision::Image<float>& a, const vision::Image<float>& b, VectorField& f,
                               const MatchCandidates& candidates, const ValidationOptions& opt, int threads);

}  // namespace shakelab::piv
