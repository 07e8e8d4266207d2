#pragma once
// Multi-pass (adaptive) PIV of an image pair, and ensemble (summed-correlation)
// PIV over many pairs.
//
// Algorithm (Scarano, Meas. Sci. Technol. 13:R1, 2002; Raffel et al., PIV: A
// Practical Guide): pass 1 correlates windows of windows_px[0] at integer offset 0.
// Each further pass takes the previous field, validated, replaced and smoothed, as
// predictor, interpolates it bilinearly onto the finer grid and either
//   * deforms both images by -/+ half the predicted displacement (bicubic warping,
//     central difference), then correlates windows at the same place, or
//   * (deform = false) shifts the two windows symmetrically by the rounded
//     predicted displacement;
// the measured residual is added to the predictor. The last pass is repeated until
// the RMS change of valid vectors falls below iteration_tolerance_px or
// final_iterations repeats have been made. Windows are zero-mean and the
// correlation is normalised by sqrt(sum a^2 sum b^2), so peak heights are
// comparable across windows (1 = perfect match).
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "shakelab/piv/correlator.hpp"
#include "shakelab/piv/field.hpp"
#include "shakelab/piv/validation.hpp"
#include "shakelab/vision/image.hpp"

namespace shakelab::piv {

// Image interpolation used for deformation. Keys bicubic convolution has a phase
// error for particle images of ~3 px that shows up as a bias of up to 0.06 px,
// periodic in the displacement (measured, docs/piv.md); the cubic B-spline
// (Unser 1999: prefilter, then 4x4 B-spline weights) is nearly free of it.
enum class Interpolation { kBSpline, kBicubic };
const char* to_string(Interpolation i);

struct PivOptions {
  std::vector<int> windows_px{64, 32, 16};  // window size per pass, non-increasing
  double overlap = 0.5;                     // fraction of the window, in [0, 1)
  bool deform = true;                       // image deformation from pass 2 on
  Interpolation interpolation = Interpolation::kBSpline;  // for deformation
  int final_iterations = 2;                 // extra repeats of the last pass (max)
  double iteration_tolerance_px = 0.01;     // RMS change that stops the repeats
  // The repeats are skipped altogether when the first pass at the last window size
  // corrects its predictor by less than this (RMS over valid vectors, px), with the
  // Gaussian sub-pixel fits only (gauss3, gauss2d). 0.05 px is the clean-image RMS
  // bound of the accuracy tests, the scale of a 16 px window's random error; these
  // fits are unbiased to within 0.013 px at any fractional shift for 2.8 px particles
  // (PivAccuracy.PeakLockingSweep), so a repeat has nothing left to correct. The
  // parabolic and centroid fits are biased in proportion to the residual (peak
  // locking) and need the repeats, which shrink it: measured in docs/piv.md,
  // "Passes". 0 = always run the repeats.
  double residual_tolerance_px = 0.05;
  SubpixelMethod subpixel = SubpixelMethod::kGauss3;
  ValidationOptions validation;
  bool smooth_predictor = true;             // 3x3 [1 2 1] smoothing of the predictor
  // Automatic mask: windows whose standard deviation (image A as correlated in
  // each pass, i.e. after deformation; fraction of full scale) is below this have
  // no texture and are masked. 0 = off; not applied in ensemble mode. The default
  // (0.002, half a grey level at 8 bits) catches only flat (blank or saturated)
  // windows; sensor noise alone exceeds it.
  double min_texture = 0.002;
  // A window is masked when more than this fraction of its pixels is masked in the
  // static mask.
  double max_masked_fraction = 0.5;
  int threads = 0;                          // 0 = all hardware threads
  // Throws Error naming the option ("windows_px", "overlap", ...) and the rule.
  void validate() const;
  // Validates against an image size: the first window must fit.
  void validate_for(int width, int height) const;
  int step_px(int pass) const;
};

// Diagnostics of one analysis.
struct PivSummary {
  std::vector<std::size_t> rejected_per_pass;  // outliers found after each pass
  std::vector<std::size_t> vectors_per_pass;
  int passes_run = 0;                          // including repeats of the last pass
  double last_change_px = 0;                   // RMS change of the final repeat
  std::vector<std::string> warnings;           // e.g. more than 1/3 of first-pass vectors failed
  MatchSummary match;                          // final image-matching check (single pairs)
};

// Images are float, any scale (typically 0..1 of full scale), same size.
// Static mask: nonzero pixels are excluded (walls, outside the cell); empty = none.
using FloatImage = vision::Image<float>;
using MaskImage = vision::Image<std::uint8_t>;

// Grid of window positions for one pass: windows of n px every step px, centred in
// the image. Window k covers columns [x0(k), x0(k) + n); centre x0(k) + n/2.
struct WindowGrid {
  int n = 0, step = 0, nx = 0, ny = 0, x_margin = 0, y_margin = 0;
  int x0(int ix) const { return x_margin + ix * step; }
  int y0(int iy) const { return y_margin + iy * step; }
  double xc(int ix) const { return x0(ix) + 0.5 * n; }
  double yc(int iy) const { return y0(iy) + 0.5 * n; }
};
WindowGrid make_grid(int width, int height, int n, int step);

// Scratch images reused from pair to pair (deformed images, B-spline
// coefficients), so that a movie does not allocate ~6 frame-sized buffers per
// pair. One workspace per concurrent analyze() call.
struct PivWorkspace {
  vision::Image<float> coeff_a, coeff_b, deformed_a, deformed_b;
  // Per-window results of a pass (peaks and offsets: about 1 MB for 16 129 windows).
  // Kept here so that every pass and pair reuses them: fresh allocations of this size
  // are mapped and page-faulted anew each time (glibc mmap). The candidates of the
  // image-matching check are found on demand (analysis.cpp, LazyCandidates).
  std::vector<Peak> peaks;
  std::vector<int> ex, ey;
  MatchCandidates candidates;
};

// Holds the FFT plans for the configured window sizes (made once) and analyses
// pairs. Thread-safety: analyze() may be called from several threads at once
// (plans are shared read-only; work buffers are per call); it itself runs
// options.threads worker threads.
class PivAnalyzer {
 public:
  explicit PivAnalyzer(PivOptions options);
  const PivOptions& options() const { return opt_; }
  // The same analyser (sharing the FFT plans: no new planning) with options.threads =
  // threads: PairPipeline runs each pair on one thread of its own.
  PivAnalyzer with_threads(int threads) const;
  VectorField analyze(const FloatImage& a, const FloatImage& b, const MaskImage* mask = nullptr,
                      PivSummary* summary = nullptr, PivWorkspace* workspace = nullptr) const;

  // Ensemble correlation: the correlation planes of all pairs are summed per window
  // before the peak search (Meinhart, Wereley & Santiago 2000), pass by pass.
  // `pairs(index, a, b)` must deliver pair `index` (0-based) into a and b and return
  // false past the last one; it is called once per pair per pass, so a movie is
  // read once per pass (streaming; memory does not grow with the number of pairs).
  using PairSource = std::function<bool(std::int64_t, FloatImage&, FloatImage&)>;
  VectorField analyze_ensemble(const PairSource& pairs, int width, int height,
                               const MaskImage* mask = nullptr, PivSummary* summary = nullptr,
                               std::int64_t* pairs_used = nullptr) const;

  // FFT work alone for one pair analysed with these options (forward transforms of
  // both windows, product, inverse, for every window of every pass including the
  // repeats actually run by the last analysis of that size): for the benchmark.
  void fft_only(int width, int height, int last_pass_repeats) const;

  const FftPlans& plans(int n) const;

 private:
  std::shared_ptr<const FftPlans> plans_ptr(int n) const;
  PivOptions opt_;
  std::vector<std::shared_ptr<const FftPlans>> plans_;  // one per distinct size
};

// Converts 16-bit frame pixels to float in [0, 1] of 2^bit_depth - 1.
void to_float(vision::ImageView<std::uint16_t> in, int bit_depth, FloatImage& out);

// Samples an image at (x - s*u, y - s*v) for every pixel, borders replicated,
// where (u, v) is the field interpolated bilinearly to each pixel centre. Used for
// deformation (s = +/-0.5). For kBSpline, `img` must hold B-spline coefficients
// (bspline_prefilter); for kBicubic the image itself (Keys, a = -0.5).
void deform_image(const FloatImage& img, const VectorField& predictor, double s, Interpolation method,
                  FloatImage& out, int threads);
// Cubic B-spline interpolation coefficients of an image (mirror boundaries).
void bspline_prefilter(const FloatImage& img, FloatImage& coeffs);

}  // namespace shakelab::piv
