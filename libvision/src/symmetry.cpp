#include "shakelab/vision/symmetry.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "shakelab/core/fft.hpp"
#include "shakelab/vision/error.hpp"

namespace shakelab::vision {
namespace detail {

// Single-precision real-to-complex FFT of one size, through the core's FFTW wrapper
// (plans made under the process-wide planner lock, so an analyser's finish() may run
// beside PIV or another analyser planning on another thread). Plans are made once
// per finish(), outside the loops over columns.
class RealFft {
 public:
  explicit RealFft(int n)
      : n_(n),
        in_(static_cast<std::size_t>(n)),
        out_(static_cast<std::size_t>(n / 2 + 1)),
        plan_(core::FftwPlan::r2c_1d(n, in_.data(), out_.data(), FFTW_ESTIMATE)) {}
  RealFft(const RealFft&) = delete;
  RealFft& operator=(const RealFft&) = delete;
  int bins() const { return n_ / 2 + 1; }
  // Power spectrum |X_k|^2, k = 0..n/2, of `x` after removing a least-squares line
  // and applying a Hann window (leakage of the strong drive line into f/2 would
  // otherwise fake a subharmonic). Normalised so that sum_{k>=1} = 1; all zeros when
  // the detrended signal is constant. Returns false in that case.
  bool power(const std::vector<double>& x, std::vector<double>& p) {
    const int n = n_;
    double st = 0, sx = 0, stt = 0, stx = 0;
    for (int i = 0; i < n; ++i) {
      st += i;
      sx += x[i];
      stt += static_cast<double>(i) * i;
      stx += i * x[i];
    }
    const double den = n * stt - st * st;
    const double slope = den > 0 ? (n * stx - st * sx) / den : 0.0;
    const double icpt = (sx - slope * st) / n;
    for (int i = 0; i < n; ++i) {
      const double hann = 0.5 - 0.5 * std::cos(2 * std::numbers::pi * i / n);
      in_.data()[i] = static_cast<float>((x[i] - icpt - slope * i) * hann);
    }
    fftwf_execute(plan_.get());
    p.assign(static_cast<std::size_t>(bins()), 0.0);
    double total = 0;
    for (int k = 0; k < bins(); ++k) {
      const fftwf_complex& o = out_.data()[k];
      p[k] = static_cast<double>(o[0]) * o[0] + static_cast<double>(o[1]) * o[1];
      if (k >= 1) total += p[k];
    }
    if (!(total > 0)) {
      std::fill(p.begin(), p.end(), 0.0);
      return false;
    }
    for (auto& v : p) v /= total;
    return true;
  }

 private:
  int n_;
  core::RealBuffer in_;
  core::ComplexBuffer out_;
  core::FftwPlan plan_;
};

// Half-width of a spectral line at `hz`, in bins: the Hann main lobe (2 bins) plus
// the spread of a drive that drifts by drift_fraction.
double line_halfwidth_bins(double hz, double bin_hz, double drift_fraction) {
  return 2.0 + drift_fraction * hz / bin_hz;
}

double band_power(const std::vector<double>& p, double hz, double bin_hz, double drift_fraction,
                  std::vector<char>* used) {
  const double c = hz / bin_hz, hw = line_halfwidth_bins(hz, bin_hz, drift_fraction);
  const int k0 = std::max(1, static_cast<int>(std::ceil(c - hw)));
  const int k1 = std::min(static_cast<int>(p.size()) - 1, static_cast<int>(std::floor(c + hw)));
  double s = 0;
  for (int k = k0; k <= k1; ++k) {
    s += p[k];
    if (used) (*used)[k] = 1;
  }
  return s;
}

// The same counts as vision::histogram, in four interleaved sub-histograms: large
// uniform areas (background, base plate) hit one bin over and over, and a single
// histogram then serialises on that bin's store-to-load dependency (this was half
// of the analysis time per frame).
std::vector<std::uint64_t> fast_histogram(ImageView<std::uint16_t> image, int bit_depth) {
  const std::uint32_t bins = 1u << bit_depth;
  std::vector<std::uint32_t> h(4 * static_cast<std::size_t>(bins), 0);
  std::uint32_t* h0 = h.data();
  std::uint32_t* h1 = h0 + bins;
  std::uint32_t* h2 = h1 + bins;
  std::uint32_t* h3 = h2 + bins;
  const std::uint32_t top = bins - 1;
  for (int y = 0; y < image.height(); ++y) {
    const auto* r = image.row(y);
    const int w = image.width();
    int x = 0;
    for (; x + 4 <= w; x += 4) {
      ++h0[std::min<std::uint32_t>(r[x], top)];
      ++h1[std::min<std::uint32_t>(r[x + 1], top)];
      ++h2[std::min<std::uint32_t>(r[x + 2], top)];
      ++h3[std::min<std::uint32_t>(r[x + 3], top)];
    }
    for (; x < w; ++x) ++h0[std::min<std::uint32_t>(r[x], top)];
  }
  std::vector<std::uint64_t> out(bins);
  for (std::uint32_t b = 0; b < bins; ++b) out[b] = std::uint64_t{h0[b]} + h1[b] + h2[b] + h3[b];
  return out;
}

double smooth_rows(const double* phi, int n, int g, std::vector<double>& prefix, std::vector<double>& smooth) {
  prefix.resize(static_cast<std::size_t>(n) + 1);
  smooth.resize(static_cast<std::size_t>(n));
  prefix[0] = 0;
  for (int y = 0; y < n; ++y) prefix[y + 1] = prefix[y] + phi[y];
  // Smoothed over g rows (zero outside [0, n): nothing below the base).
  double best = 0;
  for (int y = 0; y < n; ++y) {
    const int a = std::max(y - g / 2, 0), b = std::min(y - g / 2 + g, n);
    smooth[y] = (prefix[b] - prefix[a]) / g;
    best = std::max(best, smooth[y]);
  }
  return best;
}

DenseBed dense_bed(const double* phi, int n, double zb, int g, double grain, double dense_fraction,
                   std::vector<double>& prefix, std::vector<double>& smooth) {
  DenseBed out;
  const double fill = smooth_rows(phi, n, g, prefix, smooth);
  out.fill = fill;
  if (!(fill > 0)) return out;
  const double half = dense_fraction * fill;
  // From the base upward: the lowest dense row, then the first row above it that
  // starts a gap of at least a grain (g rows not dense, or the region top); a
  // shorter dip is a hole in the bed. Gas above that gap does not count.
  int y = n - 1;
  while (y >= 0 && smooth[y] < half) --y;
  double prev = smooth[y];
  int top = y;
  for (; y >= 0; --y) {
    const double v = smooth[y];
    if (v < half) {
      int k = 1;
      while (k < g && y - k >= 0 && smooth[y - k] < half) ++k;
      if (k >= g || y - k < 0) break;
      continue;  // a hole: the bed goes on above it
    }
    prev = v;
    top = y;
  }
  // Crossing between the row `top` (dense) and the one above (or the region top).
  double z_surf = zb - top;  // top edge of row `top`
  if (y >= 0) {
    const double v = smooth[y];
    z_surf += std::clamp((prev - half) / std::max(prev - v, 1e-12), 0.0, 1.0) - 0.5;
  }
  out.surface_px = z_surf;
  // Mass up to half a grain above the surface.
  const int y_lo = std::clamp(static_cast<int>(std::floor(zb - z_surf - 0.5 * grain)), 0, n);
  double mass = 0, moment = 0;
  for (int yy = y_lo; yy < n; ++yy) {
    mass += phi[yy];
    moment += phi[yy] * (zb - yy - 0.5);
  }
  out.com_px = mass > 0 ? moment / mass : 0.0;
  return out;
}

}  // namespace detail

const char* to_string(TemporalClass c) {
  switch (c) {
    case TemporalClass::kStatic: return "static";
    case TemporalClass::kPeriod1: return "period-1";
    case TemporalClass::kPeriod2: return "period-2";
    case TemporalClass::kAsynchronous: return "asynchronous";
    default: return "undetermined";
  }
}

const char* describe(TemporalClass c) {
  switch (c) {
    case TemporalClass::kStatic: return "static bed";
    case TemporalClass::kPeriod1: return "period-1 bed";
    case TemporalClass::kPeriod2: return "period-2 wave";
    case TemporalClass::kAsynchronous: return "asynchronous gas";
    default: return "undetermined motion";
  }
}

void SymmetryOptions::validate() const {
  auto bad = [](const std::string& what, double v, const std::string& rule) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%g", v);
    throw Error(what + " " + buf + ": expected " + rule);
  };
  if (!(fps > 0)) bad("--fps", fps, "the recording rate in frames/s (> 0)");
  if (!std::isfinite(fps)) bad("--fps", fps, "a finite recording rate in frames/s");
  if (!(shake_hz >= 0) || !std::isfinite(shake_hz)) bad("--shake-hz", shake_hz, "a frequency in Hz (> 0)");
  // Two drive periods of frames are held per column (the ring buffer): a drive far
  // slower than the camera (e.g. --shake-hz 1e-9) would ask for more memory than
  // any machine has (issue 15).
  if (shake_hz > 0 && fps / shake_hz > 1e6)
    bad("--shake-hz", shake_hz, "at most 1e6 frames per drive period (--fps / --shake-hz; two periods are held in memory)");
  if (column_px < 1) bad("--column-px", column_px, "a width >= 1 px");
  if (row_bin_px < 0) bad("row_bin_px", row_bin_px, ">= 0 px (0 = column width)");
  if (!(surface_quantile > 0 && surface_quantile < 1)) bad("surface_quantile", surface_quantile, "a fraction in (0, 1)");
  if (!(min_periods >= 2)) bad("--min-periods", min_periods, ">= 2 periods");
  if (!(min_frames_per_period >= 2)) bad("min_frames_per_period", min_frames_per_period, ">= 2");
  if (!(static_motion >= 0)) bad("--static-motion", static_motion, ">= 0 (fraction of full scale)");
  if (!(similar > 0 && similar < 1)) bad("--similar", similar, "a similarity in (0, 1)");
  if (!(period2_gap > 0 && period2_gap < 1)) bad("period2_gap", period2_gap, "a value in (0, 1)");
  if (!(half_line > 0 && half_line < 1)) bad("half_line", half_line, "a power fraction in (0, 1)");
  if (!(drift_fraction >= 0 && drift_fraction < 0.2)) bad("drift_fraction", drift_fraction, "a fraction in [0, 0.2)");
  if (min_segment_columns < 1) bad("--min-segment-columns", min_segment_columns, ">= 1 column");
  if (!(min_line_strength > 1)) bad("min_line_strength", min_line_strength, "> 1");
  if (!(grain_px >= 0) || !std::isfinite(grain_px)) bad("--particle-diameter-px", grain_px, "a diameter >= 0 px (0 = column width)");
  if (!(bed_window_px >= 0) || !std::isfinite(bed_window_px)) bad("--bed-window-d", bed_window_px, "a width >= 0");
  if (!(dense_fraction > 0 && dense_fraction < 1)) bad("dense_fraction", dense_fraction, "a fraction in (0, 1)");
  if (!(static_bed_grains >= 0)) bad("static_bed_grains", static_bed_grains, ">= 0 grains");
  binarize.validate();
}

struct SymmetryAnalyzer::Impl {
  SymmetryOptions opt;
  int width = 0, height = 0;
  Strip region, strip;
  int ncol = 0, nrb = 0, row_bin = 0;
  std::vector<int> col_begin;  // ncol + 1 entries
  ColumnSignals sig;
  // Lags in frames: 1, tau, 2 tau (the last two fractional).
  double tau = 0;
  int ring_size = 2;
  std::vector<float> ring;  // ring_size x (ncol * nrb) block means, fraction of full scale
  std::vector<double> mean, m2;  // Welford per block
  std::vector<double> d1, dt, d2t;  // per column sums of squared differences
  std::int64_t lag_frames = 0;      // frames that entered d1/dt/d2t
  std::int64_t base_frames = 0;     // frames added with a base row
  // scratch
  Image<std::uint8_t> bin;
  std::vector<double> strip_sum;  // per column, raw levels
  std::vector<double> block;
  std::vector<std::int32_t> counts;  // ncol x region rows
  // Bed signals: columns gathered per column ([win_lo, win_hi] inclusive), smoothing
  // length in rows.
  int win = 0, grain_rows = 1;
  double grain = 0;
  std::vector<double> phi, prefix, smooth;  // scratch: a window's solid fraction per row
  std::vector<std::int32_t> wsum;          // scratch: a window's solid pixels per row

  const float* slot(std::int64_t frame) const {
    return ring.data() + static_cast<std::size_t>(frame % ring_size) * ncol * nrb;
  }
  float* slot(std::int64_t frame) {
    return ring.data() + static_cast<std::size_t>(frame % ring_size) * ncol * nrb;
  }
};

SymmetryAnalyzer::SymmetryAnalyzer(const SymmetryOptions& options, int width, int height)
    : impl_(std::make_unique<Impl>()) {
  options.validate();
  auto& m = *impl_;
  m.opt = options;
  m.width = width;
  m.height = height;
  if (width < 1 || height < 1) throw Error("symmetry: empty frames");
  m.region = options.region.rows() > 0 ? options.region : Strip{0, height};
  check_strip(m.region, height, "--rows");
  m.strip = options.strip.rows() > 0 ? options.strip : m.region;
  check_strip(m.strip, height, "--strip-y");
  // The strip is summed in the same pass over the region's rows.
  if (m.strip.row_begin < m.region.row_begin || m.strip.row_end > m.region.row_end)
    throw Error("--strip-y " + std::to_string(m.strip.row_begin) + ":" + std::to_string(m.strip.row_end) +
                ": the strip must lie within the analysed rows " + std::to_string(m.region.row_begin) + ":" +
                std::to_string(m.region.row_end) + " (--rows)");
  if (options.column_px > width)
    throw Error("--column-px " + std::to_string(options.column_px) + ": wider than the " + std::to_string(width) +
                " px frame");
  // A remainder narrower than half a column joins the last column (a sliver of a
  // few px would be a column with too few pixels to measure).
  m.ncol = std::max(1, width / options.column_px);
  if (width - m.ncol * options.column_px >= (options.column_px + 1) / 2) ++m.ncol;
  for (int c = 0; c < m.ncol; ++c) m.col_begin.push_back(c * options.column_px);
  m.col_begin.push_back(width);
  if (options.shake_hz > 0) {
    m.tau = options.fps / options.shake_hz;
    m.ring_size = static_cast<int>(std::floor(2 * m.tau)) + 2;
  }
  m.row_bin = options.row_bin_px > 0 ? options.row_bin_px : options.column_px;
  if (options.row_bin_px == 0) {
    // Automatic block height: square blocks, made taller while the ring buffer
    // would exceed kMaxRingBytes (narrow columns at a high frame rate).
    constexpr double kMaxRingBytes = 64.0 * 1024 * 1024;
    while (m.row_bin < m.region.rows() &&
           static_cast<double>(m.ring_size) * m.ncol * ((m.region.rows() + m.row_bin - 1) / m.row_bin) * sizeof(float) >
               kMaxRingBytes)
      m.row_bin *= 2;
  }
  m.nrb = (m.region.rows() + m.row_bin - 1) / m.row_bin;
  m.sig.columns = m.ncol;
  const std::size_t nb = static_cast<std::size_t>(m.ncol) * m.nrb;
  m.ring.assign(static_cast<std::size_t>(m.ring_size) * nb, 0.0f);
  m.mean.assign(nb, 0.0);
  m.m2.assign(nb, 0.0);
  m.d1.assign(static_cast<std::size_t>(m.ncol), 0.0);
  m.dt = m.d1;
  m.d2t = m.d1;
  m.strip_sum.resize(static_cast<std::size_t>(m.ncol));
  m.block.resize(nb);
  m.counts.resize(static_cast<std::size_t>(m.ncol) * m.region.rows());
  m.grain = options.grain_px > 0 ? options.grain_px : options.column_px;
  m.grain_rows = std::max(1, static_cast<int>(std::lround(m.grain)));
  // Columns on each side so that the window spans about bed_window_px.
  m.win = options.bed_window_px > options.column_px
              ? static_cast<int>(std::lround(0.5 * (options.bed_window_px / options.column_px - 1)))
              : 0;
  m.phi.resize(static_cast<std::size_t>(m.region.rows()));
  m.prefix.resize(static_cast<std::size_t>(m.region.rows()) + 1);
  m.smooth.resize(static_cast<std::size_t>(m.region.rows()));
  m.wsum.resize(static_cast<std::size_t>(m.region.rows()));
}

SymmetryAnalyzer::~SymmetryAnalyzer() = default;
std::int64_t SymmetryAnalyzer::frames() const { return impl_->sig.frames; }
int SymmetryAnalyzer::row_bin_px() const { return impl_->row_bin; }
int SymmetryAnalyzer::columns() const { return impl_->ncol; }
const ColumnSignals& SymmetryAnalyzer::signals() const { return impl_->sig; }

void SymmetryAnalyzer::add(ImageView<std::uint16_t> frame, int bit_depth) {
  add(frame, bit_depth, std::nan(""));
}

namespace {

// Background level and half-width of the background band for the two-sided
// threshold: the histogram's mode, and the Otsu level of the histogram folded about
// it (|v - mode|), so that dark and light particles both lie outside the band.
std::pair<int, int> two_sided_band(const std::vector<std::uint64_t>& h) {
  const int n = static_cast<int>(h.size());
  int mode = 0;
  for (int v = 1; v < n; ++v)
    if (h[v] > h[mode]) mode = v;
  std::vector<std::uint64_t> folded(static_cast<std::size_t>(n), 0);
  for (int v = 0; v < n; ++v) folded[static_cast<std::size_t>(std::abs(v - mode))] += h[v];
  return {mode, otsu_level(folded)};
}

}  // namespace

void SymmetryAnalyzer::add(ImageView<std::uint16_t> frame, int bit_depth, double base_row_px) {
  add(frame, bit_depth, base_row_px, std::nan(""));
}

void SymmetryAnalyzer::add(ImageView<std::uint16_t> frame, int bit_depth, double base_row_px, double lid_row_px) {
  auto& m = *impl_;
  if (frame.width() != m.width || frame.height() != m.height)
    throw Error("symmetry: frame " + std::to_string(m.sig.frames) + " is " + std::to_string(frame.width()) + "x" +
                std::to_string(frame.height()) + ", expected " + std::to_string(m.width) + "x" +
                std::to_string(m.height));
  const int rh = m.region.rows();
  const float full = static_cast<float>((1u << bit_depth) - 1u);
  const ImageView<std::uint16_t> reg = frame.sub({0, m.region.row_begin, m.width, rh});
  // Global thresholds (Otsu, fixed) without clean-up are applied inline in the pass
  // below, with the level vision::binarize would use; other methods binarize first.
  const auto& bo = m.opt.binarize;
  const bool inline_threshold = bo.method != ThresholdMethod::kAdaptive && bo.open_radius_px == 0 &&
                                bo.close_radius_px == 0;
  std::uint32_t level = 0;
  // Two-sided: solid where value < lo or value > hi.
  const bool two_sided = inline_threshold && m.opt.two_sided && bo.method == ThresholdMethod::kOtsu;
  std::uint32_t lo = 0, hi = 0;
  if (two_sided) {
    const auto [mode, half] = two_sided_band(detail::fast_histogram(reg, bit_depth));
    lo = static_cast<std::uint32_t>(std::max(0, mode - half));
    hi = static_cast<std::uint32_t>(mode + half);
  } else if (inline_threshold) {
    const double lv = bo.method == ThresholdMethod::kFixed ? bo.level * full
                                                           : static_cast<double>(otsu_level(detail::fast_histogram(reg, bit_depth)));
    // binarize: particle where value > level (or, inverted, where value <= level).
    level = static_cast<std::uint32_t>(std::clamp(std::floor(lv), -1.0, 65535.0) + 1);  // value >= level
  } else {
    binarize(reg, bit_depth, bo, m.bin);
  }
  const bool invert = bo.invert;

  // One pass over the region: raw block sums and solid-pixel counts per column and row.
  std::fill(m.block.begin(), m.block.end(), 0.0);
  std::fill(m.strip_sum.begin(), m.strip_sum.end(), 0.0);
  const int s0 = m.strip.row_begin - m.region.row_begin, s1 = m.strip.row_end - m.region.row_begin;
  for (int y = 0; y < rh; ++y) {
    const auto* r = reg.row(y);
    const auto* b = inline_threshold ? nullptr : m.bin.row(y);
    double* blk = m.block.data() + (y / m.row_bin);
    const bool in_strip = y >= s0 && y < s1;
    for (int c = 0; c < m.ncol; ++c) {
      std::uint32_t s = 0, n = 0;
      const int x0 = m.col_begin[c], x1 = m.col_begin[c + 1];
      if (b) {
        for (int x = x0; x < x1; ++x) {
          s += r[x];
          n += b[x] >> 7;  // binarize writes 0 or 255
        }
      } else if (two_sided) {
        for (int x = x0; x < x1; ++x) {
          s += r[x];
          n += (r[x] < lo) | (r[x] > hi);
        }
      } else {
        for (int x = x0; x < x1; ++x) {
          s += r[x];
          n += r[x] >= level;
        }
        if (invert) n = static_cast<std::uint32_t>(x1 - x0) - n;
      }
      blk[static_cast<std::size_t>(c) * m.nrb] += s;
      if (in_strip) m.strip_sum[c] += s;
      m.counts[static_cast<std::size_t>(c) * rh + y] = static_cast<std::int32_t>(n);
    }
  }

  // Time signals.
  for (int c = 0; c < m.ncol; ++c) {
    const std::int32_t* cnt = m.counts.data() + static_cast<std::size_t>(c) * rh;
    double total = 0, moment = 0;
    for (int y = 0; y < rh; ++y) {
      total += cnt[y];
      moment += cnt[y] * (rh - y - 0.5);
    }
    float surface = 0, com = 0;
    if (total > 0) {
      com = static_cast<float>(moment / total);
      const double target = m.opt.surface_quantile * total;
      double cum = 0;
      for (int y = 0; y < rh; ++y) {
        if (cnt[y] > 0 && cum + cnt[y] >= target) {
          surface = static_cast<float>(rh - (y + (target - cum) / cnt[y]));
          break;
        }
        cum += cnt[y];
      }
    }
    const double strip_px = static_cast<double>(m.col_begin[c + 1] - m.col_begin[c]) * m.strip.rows();
    m.sig.surface_px.push_back(surface);
    m.sig.com_px.push_back(com);
    m.sig.intensity.push_back(static_cast<float>(m.strip_sum[c] / (strip_px * full)));
  }

  // Bed signals, per column over its window. Rows [0, y_end) of the region lie above
  // the base (at least 1 px, clear of its soft edge); heights are measured from zb.
  {
    if (std::isfinite(base_row_px)) ++m.base_frames;
    const double zb = std::isfinite(base_row_px) ? base_row_px - m.region.row_begin : static_cast<double>(rh);
    const int y_end = std::clamp(static_cast<int>(std::floor(zb - 1.5)) + 1, 0, rh);
    // Rows from y_begin on lie below the lid (at least 1 px, clear of its soft edge).
    const int y_begin = std::isfinite(lid_row_px)
                            ? std::clamp(static_cast<int>(std::ceil(lid_row_px - m.region.row_begin + 0.5)), 0, y_end)
                            : 0;
    const int g = m.grain_rows;
    // The window's solid-pixel count per row, kept as a running sum across columns
    // (add the column entering on the right, drop the one leaving on the left).
    std::fill(m.wsum.begin(), m.wsum.begin() + y_end, 0);
    int w_lo = 0, w_hi = -1;  // columns in wsum: [w_lo, w_hi]
    for (int c = 0; c < m.ncol; ++c) {
      const int c0 = std::max(0, c - m.win), c1 = std::min(m.ncol - 1, c + m.win);
      for (; w_hi < c1; ++w_hi) {
        const std::int32_t* k = m.counts.data() + static_cast<std::size_t>(w_hi + 1) * rh;
        for (int y = 0; y < y_end; ++y) m.wsum[y] += k[y];
      }
      for (; w_lo < c0; ++w_lo) {
        const std::int32_t* k = m.counts.data() + static_cast<std::size_t>(w_lo) * rh;
        for (int y = 0; y < y_end; ++y) m.wsum[y] -= k[y];
      }
      const int w_px = m.col_begin[c1 + 1] - m.col_begin[c0];
      const double inv_w = 1.0 / w_px;
      for (int y = 0; y < y_end; ++y) m.phi[y] = m.wsum[y] * inv_w;
      // bed_fill is the covered fraction's maximum whichever weight the bed uses.
      double fill = -1;
      if (m.opt.bed_line_density) {
        fill = detail::smooth_rows(m.phi.data() + y_begin, y_end - y_begin, g, m.prefix, m.smooth);
        // -ln(1 - c): grain cross-sections along the line of sight per px of the row
        // for randomly overlapping grains (Boolean model); a fully covered row says
        // only that there are at least ln(2 W) (c capped half a pixel below full).
        const double c_max = 1.0 - 0.5 * inv_w;
        for (int y = 0; y < y_end; ++y) m.phi[y] = -std::log1p(-std::min(m.phi[y], c_max));
      }
      const detail::DenseBed bed = detail::dense_bed(m.phi.data() + y_begin, y_end - y_begin, zb - y_begin, g, m.grain,
                                                     m.opt.dense_fraction, m.prefix, m.smooth);
      const auto surface = static_cast<float>(bed.surface_px), com = static_cast<float>(bed.com_px);
      if (fill < 0) fill = bed.fill;
      m.sig.bed_surface_px.push_back(surface);
      m.sig.bed_com_px.push_back(com);
      m.sig.bed_fill.push_back(static_cast<float>(fill));
    }
  }

  // Block means into the ring, per-block Welford statistics.
  const std::int64_t n = m.sig.frames;
  float* cur = m.slot(n);
  const double nn = static_cast<double>(n + 1);
  for (int c = 0; c < m.ncol; ++c) {
    const int wc = m.col_begin[c + 1] - m.col_begin[c];
    for (int yb = 0; yb < m.nrb; ++yb) {
      const int rows = std::min(m.row_bin, rh - yb * m.row_bin);
      const std::size_t i = static_cast<std::size_t>(c) * m.nrb + yb;
      const double v = m.block[i] / (static_cast<double>(wc) * rows * full);
      cur[i] = static_cast<float>(v);
      const double delta = v - m.mean[i];
      m.mean[i] += delta / nn;
      m.m2[i] += delta * (v - m.mean[i]);
    }
  }
  // Lagged differences, once the oldest lag is in the ring (the same frames enter
  // every lag, so the three sums are comparable).
  const int oldest = m.ring_size - 1;
  if (n >= oldest) {
    const int i1 = static_cast<int>(std::floor(m.tau)), i2 = static_cast<int>(std::floor(2 * m.tau));
    const float w1 = static_cast<float>(m.tau - i1), w2 = static_cast<float>(2 * m.tau - i2);
    const float* p1 = m.slot(n - 1);
    const bool lags = m.tau > 0;
    const float* a0 = lags ? m.slot(n - i1) : p1;
    const float* a1 = lags ? m.slot(n - i1 - 1) : p1;
    const float* b0 = lags ? m.slot(n - i2) : p1;
    const float* b1 = lags ? m.slot(n - i2 - 1) : p1;
    for (int c = 0; c < m.ncol; ++c) {
      double s1 = 0, st = 0, s2 = 0;
      const std::size_t o = static_cast<std::size_t>(c) * m.nrb;
      for (int yb = 0; yb < m.nrb; ++yb) {
        const std::size_t i = o + yb;
        const float v = cur[i];
        const float e1 = v - p1[i];
        const float et = v - ((1 - w1) * a0[i] + w1 * a1[i]);
        const float e2 = v - ((1 - w2) * b0[i] + w2 * b1[i]);
        s1 += e1 * e1;
        st += et * et;
        s2 += e2 * e2;
      }
      m.d1[c] += s1;
      m.dt[c] += st;
      m.d2t[c] += s2;
    }
    ++m.lag_frames;
  }
  ++m.sig.frames;
}

namespace {

std::vector<double> column_series(const std::vector<float>& v, int columns, std::int64_t frames, int c) {
  std::vector<double> s(static_cast<std::size_t>(frames));
  for (std::int64_t t = 0; t < frames; ++t) s[t] = v[static_cast<std::size_t>(t) * columns + c];
  return s;
}

std::vector<double> mean_series(const std::vector<float>& v, int columns, std::int64_t frames) {
  std::vector<double> s(static_cast<std::size_t>(frames), 0.0);
  for (std::int64_t t = 0; t < frames; ++t) {
    double a = 0;
    for (int c = 0; c < columns; ++c) a += v[static_cast<std::size_t>(t) * columns + c];
    s[t] = a / columns;
  }
  return s;
}

double clamp01(double v) { return std::clamp(v, 0.0, 1.0); }

std::string format_extent(double a, double b, const char* unit) {
  char buf[96];
  auto num = [](double v) {
    char s[32];
    std::snprintf(s, sizeof s, "%.1f", v);
    std::string t(s);
    if (t.size() > 2 && t.compare(t.size() - 2, 2, ".0") == 0) t.resize(t.size() - 2);
    return t;
  };
  std::snprintf(buf, sizeof buf, "%s\xE2\x80\x93%s %s", num(a).c_str(), num(b).c_str(), unit);
  return buf;
}

}  // namespace

void classify_column(ColumnMeasures& m, const SymmetryOptions& o, double motion, double static_threshold) {
  using C = TemporalClass;
  const double s1 = m.similarity_1, s2 = m.similarity_2;
  if (motion < static_threshold) {
    m.raw_cls = C::kStatic;
    m.confidence = static_threshold > 0 ? clamp01((static_threshold - motion) / static_threshold) : 0.0;
  } else if (s2 >= o.similar && s2 - s1 >= o.period2_gap && m.power_half >= o.half_line) {
    m.raw_cls = C::kPeriod2;
    m.confidence = clamp01(std::min({(s2 - o.similar) / (1 - o.similar), (s2 - s1 - o.period2_gap) / o.period2_gap,
                                     (m.power_half - o.half_line) / o.half_line}));
  } else if (s1 >= o.similar) {
    m.raw_cls = C::kPeriod1;
    m.confidence = clamp01((s1 - o.similar) / (1 - o.similar));
  } else if (s2 < o.similar) {
    m.raw_cls = C::kAsynchronous;
    m.confidence = clamp01(std::min((o.similar - std::max(s1, s2)) / o.similar, m.broadband));
  } else {
    // Similar after two periods but without the gap or the f/2 line: cannot tell.
    m.raw_cls = C::kUndetermined;
    m.confidence = 0;
  }
  m.cls = m.raw_cls;
}

double class_agreement(const SymmetryResult& a, const SymmetryResult& b) {
  if (a.columns.empty() || a.columns.size() != b.columns.size()) return std::nan("");
  std::size_t same = 0;
  for (std::size_t i = 0; i < a.columns.size(); ++i) same += a.columns[i].cls == b.columns[i].cls;
  return static_cast<double>(same) / a.columns.size();
}

struct SeriesMeasurer::Impl {
  std::int64_t n = 0;
  double fps = 0, shake_hz = 0, drift = 0;
  std::unique_ptr<detail::RealFft> fft;
  std::vector<double> p;
};

SeriesMeasurer::SeriesMeasurer(std::int64_t frames, double fps, double shake_hz, double drift_fraction)
    : impl_(std::make_unique<Impl>()) {
  impl_->n = frames;
  impl_->fps = fps;
  impl_->shake_hz = shake_hz;
  impl_->drift = drift_fraction;
  if (frames >= 16) impl_->fft = std::make_unique<detail::RealFft>(static_cast<int>(frames));
}
SeriesMeasurer::~SeriesMeasurer() = default;

SeriesMeasures SeriesMeasurer::measure(const std::vector<double>& h, std::vector<double>* power) {
  auto& m = *impl_;
  SeriesMeasures r;
  const std::int64_t n = std::min<std::int64_t>(m.n, static_cast<std::int64_t>(h.size()));
  if (power) power->clear();
  if (n < 2 || !(m.shake_hz > 0)) return r;
  double mean = 0;
  for (std::int64_t t = 0; t < n; ++t) mean += h[t];
  mean /= n;
  double var = 0;
  for (std::int64_t t = 0; t < n; ++t) var += (h[t] - mean) * (h[t] - mean);
  var /= n;
  if (!(var > 0)) return r;
  const double tau = m.fps / m.shake_hz;
  const int i1 = static_cast<int>(std::floor(tau)), i2 = static_cast<int>(std::floor(2 * tau));
  const double w1 = tau - i1, w2 = 2 * tau - i2;
  double d1 = 0, dt = 0, d2t = 0;
  std::int64_t k = 0;
  // The same frames enter every lag (from i2 + 1 on), as in the block similarity.
  for (std::int64_t t = i2 + 1; t < n; ++t, ++k) {
    const double v = h[t];
    const double e1 = v - h[t - 1];
    const double et = v - ((1 - w1) * h[t - i1] + w1 * h[t - i1 - 1]);
    const double e2 = v - ((1 - w2) * h[t - i2] + w2 * h[t - i2 - 1]);
    d1 += e1 * e1;
    dt += et * et;
    d2t += e2 * e2;
  }
  if (k == 0) return r;
  r.varies = true;
  r.similarity_1 = 1 - dt / k / (2 * var);
  r.similarity_2 = 1 - d2t / k / (2 * var);
  r.motion_rms = std::sqrt(std::max(0.0, var - 0.5 * d1 / k));
  if (m.fft && m.fft->power(h, m.p)) {
    const double bin_hz = m.fps / m.n, f = m.shake_hz;
    r.power_half = detail::band_power(m.p, 0.5 * f, bin_hz, m.drift, nullptr);
    r.power_1 = detail::band_power(m.p, f, bin_hz, m.drift, nullptr);
    r.power_2 = detail::band_power(m.p, 2 * f, bin_hz, m.drift, nullptr);
    std::vector<char> used(m.p.size(), 0);
    for (int hh = 1; hh <= 8 && 0.5 * hh * f < 0.5 * m.fps; ++hh)
      detail::band_power(m.p, 0.5 * hh * f, bin_hz, m.drift, &used);
    double lines = 0;
    for (std::size_t i = 1; i < m.p.size(); ++i)
      if (used[i]) lines += m.p[i];
    r.broadband = clamp01(1 - lines);
    if (power) *power = m.p;
  }
  return r;
}

DriveEstimate estimate_drive_frequency(const ColumnSignals& s, double fps, const SymmetryOptions& o) {
  DriveEstimate d;
  const std::int64_t n = s.frames;
  if (n < 16 || s.columns < 1) {
    d.note = "too few frames (" + std::to_string(n) + ") to find a spectral line";
    return d;
  }
  detail::RealFft fft(static_cast<int>(n));
  std::vector<double> sum(static_cast<std::size_t>(fft.bins()), 0.0), p;
  int used = 0;
  for (const auto* v : {&s.surface_px, &s.com_px, &s.intensity}) {
    if (fft.power(mean_series(*v, s.columns, n), p)) {
      for (std::size_t k = 0; k < p.size(); ++k) sum[k] += p[k];
      ++used;
    }
  }
  if (used == 0) {
    d.note = "the cell-averaged signals do not change (nothing moves)";
    return d;
  }
  // The line must complete at least min_periods periods in the record (k = periods).
  const int k_lo = std::max(2, static_cast<int>(std::ceil(o.min_periods)));
  const int k_hi = fft.bins() - 2;
  if (k_hi <= k_lo) {
    d.note = "the record is too short to hold " + std::to_string(k_lo) + " periods";
    return d;
  }
  int kp = k_lo;
  for (int k = k_lo; k <= k_hi; ++k)
    if (sum[k] > sum[kp]) kp = k;
  std::vector<double> rest(sum.begin() + k_lo, sum.begin() + k_hi + 1);
  std::nth_element(rest.begin(), rest.begin() + rest.size() / 2, rest.end());
  const double median = std::max(rest[rest.size() / 2], 1e-300);
  const double bin_hz = fps / n;
  const double hw = detail::line_halfwidth_bins(kp * bin_hz, bin_hz, o.drift_fraction);
  const double line = detail::band_power(sum, kp * bin_hz, bin_hz, o.drift_fraction, nullptr);
  d.line_strength = line / (median * (2 * hw + 1));
  // Gaussian (log-parabolic) interpolation of the peak: unbiased for a Hann lobe to
  // a few hundredths of a bin.
  double delta = 0;
  if (sum[kp - 1] > 0 && sum[kp] > 0 && sum[kp + 1] > 0) {
    const double a = std::log(sum[kp - 1]), b = std::log(sum[kp]), c = std::log(sum[kp + 1]);
    const double den = a - 2 * b + c;
    if (den < 0) delta = std::clamp(0.5 * (a - c) / den, -0.5, 0.5);
  }
  d.shake_hz = (kp + delta) * bin_hz;
  char buf[200];
  if (d.line_strength < o.min_line_strength) {
    std::snprintf(buf, sizeof buf,
                  "no clear spectral line: the strongest, at %.4g Hz, is only %.3g x the background (need %.3g)",
                  d.shake_hz, d.line_strength, o.min_line_strength);
    d.note = buf;
    return d;
  }
  d.found = true;
  std::snprintf(buf, sizeof buf, "strongest line of the cell-averaged signals, %.3g x the background", d.line_strength);
  d.note = buf;
  return d;
}

std::vector<Segment> segment_columns(std::vector<ColumnMeasures>& cols, int min_len) {
  auto runs = [&] {
    std::vector<Segment> r;
    for (int c = 0; c < static_cast<int>(cols.size()); ++c) {
      if (r.empty() || r.back().cls != cols[c].cls)
        r.push_back({cols[c].cls, c, c, cols[c].begin_px, cols[c].end_px});
      else
        r.back().last_column = c, r.back().end_px = cols[c].end_px;
    }
    return r;
  };
  for (bool changed = true; changed;) {
    changed = false;
    auto r = runs();
    // A node of a standing wave moves with the base only (period 1, or static on a
    // still base), or hardly at all, so that its measures decide nothing
    // (undetermined): such a run between two period-2 runs, narrower than the wider
    // of them, is part of the wave.
    // A node may hold runs of several of these classes side by side (period-1 where
    // the base's motion is left, undetermined where nothing decides): the whole
    // stretch between the two period-2 runs counts.
    const auto node_like = [](TemporalClass c) {
      return c == TemporalClass::kPeriod1 || c == TemporalClass::kStatic || c == TemporalClass::kUndetermined;
    };
    const auto width = [&](std::size_t j) { return r[j].last_column - r[j].first_column + 1; };
    for (std::size_t i = 1; i + 1 < r.size() && !changed; ++i) {
      if (!node_like(r[i].cls) || r[i - 1].cls != TemporalClass::kPeriod2) continue;
      std::size_t j = i;
      while (j + 1 < r.size() && node_like(r[j + 1].cls)) ++j;
      if (j + 1 >= r.size() || r[j + 1].cls != TemporalClass::kPeriod2) continue;
      const int w = r[j].last_column - r[i].first_column + 1;
      if (w < std::max(width(i - 1), width(j + 1))) {
        for (int c = r[i].first_column; c <= r[j].last_column; ++c) cols[c].cls = TemporalClass::kPeriod2;
        changed = true;
      }
    }
    if (changed) continue;
    // Shortest first, so that a stray column inside a short run is resolved first.
    std::vector<std::size_t> order(r.size());
    for (std::size_t i = 0; i < r.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return r[a].last_column - r[a].first_column < r[b].last_column - r[b].first_column;
    });
    for (std::size_t i : order) {
      if (i == 0 || i + 1 >= r.size()) continue;
      const int len = r[i].last_column - r[i].first_column + 1;
      if (len < min_len && r[i - 1].cls == r[i + 1].cls) {
        for (int c = r[i].first_column; c <= r[i].last_column; ++c) cols[c].cls = r[i - 1].cls;
        changed = true;
        break;
      }
    }
  }
  return runs();
}

std::string summarize(const SymmetryResult& r, double diameter_px) {
  if (!r.determined) {
    std::string s = "undetermined";
    if (!r.warnings.empty()) s += ": " + r.warnings.front();
    return s;
  }
  std::vector<Segment> seg = r.segments;
  std::stable_sort(seg.begin(), seg.end(),
                   [](const Segment& a, const Segment& b) { return a.end_px - a.begin_px > b.end_px - b.begin_px; });
  std::string out;
  int short_runs = 0;
  for (const auto& s : seg) {
    // Runs too short to be absorbed (e.g. one mixed column at a boundary) stay in
    // the segment list but would clutter the line.
    if (seg.size() > 1 && s.last_column - s.first_column + 1 < r.min_segment_columns) {
      ++short_runs;
      continue;
    }
    if (!out.empty()) out += ", ";
    out += describe(s.cls);
    out += " for x in ";
    out += diameter_px > 0 ? format_extent(s.begin_px / diameter_px, s.end_px / diameter_px, "d")
                           : format_extent(s.begin_px, s.end_px, "px");
  }
  if (short_runs > 0)
    out += " (and " + std::to_string(short_runs) + " narrower segment" + (short_runs > 1 ? "s" : "") + ")";
  return out;
}

SymmetryResult SymmetryAnalyzer::finish() const {
  const auto& m = *impl_;
  const auto& o = m.opt;
  SymmetryResult r;
  r.fps = o.fps;
  r.frames = m.sig.frames;
  r.shake_hz = o.shake_hz;
  char buf[256];
  bool similarity_ok = o.shake_hz > 0;
  if (!(o.shake_hz > 0)) {
    r.drive = estimate_drive_frequency(m.sig, o.fps, o);
    if (r.drive.found) {
      r.shake_hz = r.drive.shake_hz;
      r.shake_hz_estimated = true;
      std::snprintf(buf, sizeof buf,
                    "drive frequency estimated as %.5g Hz only after the pass; the stroboscopic similarity needs "
                    "it: analyse again with shake_hz = %.5g",
                    r.shake_hz, r.shake_hz);
      r.warnings.push_back(buf);
    } else {
      r.warnings.push_back("drive frequency unknown and not detectable (" + r.drive.note + "); give --shake-hz");
    }
  }
  bool ok = similarity_ok && r.frames > 0;
  if (r.shake_hz > 0) {
    r.frames_per_period = o.fps / r.shake_hz;
    r.periods = r.frames / r.frames_per_period;
    if (r.frames_per_period < o.min_frames_per_period) {
      std::snprintf(buf, sizeof buf,
                    "frame rate %.5g frames/s is below %.3g x the drive frequency %.5g Hz (%.3g frames per period): "
                    "the motion within a period is not resolved",
                    o.fps, o.min_frames_per_period, r.shake_hz, r.frames_per_period);
      r.warnings.push_back(buf);
      ok = false;
    }
    if (r.periods < o.min_periods) {
      std::snprintf(buf, sizeof buf, "only %.3g drive periods recorded (%lld frames); need at least %.3g", r.periods,
                    static_cast<long long>(r.frames), o.min_periods);
      r.warnings.push_back(buf);
      ok = false;
    }
  }
  if (ok && m.lag_frames < 1) {
    r.warnings.push_back("too few frames to compare frames two periods apart");
    ok = false;
  }
  r.determined = ok;

  // Per-column measures.
  const std::int64_t n = r.frames;
  const bool spectra = r.shake_hz > 0 && n >= 16;
  std::unique_ptr<detail::RealFft> fft;
  const double bin_hz = n > 0 ? o.fps / n : 0;
  int map_bins = 0;
  if (spectra) {
    fft = std::make_unique<detail::RealFft>(static_cast<int>(n));
    const double f_max = std::min(0.5 * o.fps, 2.5 * r.shake_hz);
    map_bins = std::min(fft->bins(), static_cast<int>(std::floor(f_max / bin_hz)) + 1);
    for (int k = 0; k < map_bins; ++k) r.frequency_hz.push_back(k * bin_hz);
    r.spectrum.assign(static_cast<std::size_t>(m.ncol) * map_bins, 0.0f);
  }
  std::vector<double> comb, p, pb;
  std::vector<char> used;
  std::unique_ptr<SeriesMeasurer> bed;
  if (r.shake_hz > 0) bed = std::make_unique<SeriesMeasurer>(n, o.fps, r.shake_hz, o.drift_fraction);
  // The container frame is known when every frame came with its base row: then the
  // bed's centre of mass decides; else the grey-level blocks do (docs/symmetry.md,
  // "Which signals decide").
  r.container_frame = n > 0 && m.base_frames == n;
  for (int c = 0; c < m.ncol; ++c) {
    ColumnMeasures cm;
    cm.begin_px = m.col_begin[c];
    cm.end_px = m.col_begin[c + 1];
    double var = 0;
    for (int yb = 0; yb < m.nrb; ++yb) var += m.m2[static_cast<std::size_t>(c) * m.nrb + yb];
    var /= std::max<std::int64_t>(n, 1);
    const double lf = static_cast<double>(std::max<std::int64_t>(m.lag_frames, 1));
    // Lag-1 autocovariance summed over blocks: white sensor noise averages out of it.
    const double cov1 = var - 0.5 * m.d1[c] / lf;
    cm.motion_rms = std::sqrt(std::max(0.0, cov1) / m.nrb);
    if (var > 0 && m.lag_frames > 0 && similarity_ok) {
      cm.pixel_similarity_1 = 1 - m.dt[c] / lf / (2 * var);
      cm.pixel_similarity_2 = 1 - m.d2t[c] / lf / (2 * var);
    }
    SeriesMeasures b;
    if (bed) b = bed->measure(column_series(m.sig.bed_com_px, m.ncol, n, c), spectra ? &pb : nullptr);
    cm.bed_motion_px = b.motion_rms;
    // The lab-frame spectra: surface, centre of mass, strip intensity, averaged.
    if (spectra) {
      comb.assign(static_cast<std::size_t>(fft->bins()), 0.0);
      int k = 0;
      for (const auto* v : {&m.sig.surface_px, &m.sig.com_px, &m.sig.intensity})
        if (fft->power(column_series(*v, m.ncol, n, c), p)) {
          for (std::size_t i = 0; i < p.size(); ++i) comb[i] += p[i];
          ++k;
        }
      if (k > 0) {
        for (auto& v : comb) v /= k;
        if (!r.container_frame) {
          used.assign(comb.size(), 0);
          const double f = r.shake_hz;
          cm.power_half = detail::band_power(comb, 0.5 * f, bin_hz, o.drift_fraction, nullptr);
          cm.power_1 = detail::band_power(comb, f, bin_hz, o.drift_fraction, nullptr);
          cm.power_2 = detail::band_power(comb, 2 * f, bin_hz, o.drift_fraction, nullptr);
          double lines = 0;
          for (int h = 1; h <= 8 && 0.5 * h * f < 0.5 * o.fps; ++h)
            detail::band_power(comb, 0.5 * h * f, bin_hz, o.drift_fraction, &used);
          for (std::size_t i = 1; i < comb.size(); ++i)
            if (used[i]) lines += comb[i];
          cm.broadband = clamp01(1 - lines);
        }
      }
      // Map: in the container frame the bed's spectrum joins the three (weight 1 of 4).
      const bool with_bed = r.container_frame && b.varies && !pb.empty();
      const double wk = k + (with_bed ? 1 : 0);
      if (wk > 0)
        for (int bb = 0; bb < map_bins; ++bb)
          r.spectrum[static_cast<std::size_t>(c) * map_bins + bb] =
              static_cast<float>((comb[bb] * k + (with_bed ? pb[bb] : 0.0)) / wk);
    }
    if (r.container_frame) {
      if (similarity_ok) {
        cm.similarity_1 = b.similarity_1;
        cm.similarity_2 = b.similarity_2;
      }
      cm.power_half = b.power_half;
      cm.power_1 = b.power_1;
      cm.power_2 = b.power_2;
      cm.broadband = b.broadband;
    } else {
      cm.similarity_1 = cm.pixel_similarity_1;
      cm.similarity_2 = cm.pixel_similarity_2;
    }
    // Static: in the lab frame, no coherent grey-level change; in the container frame
    // (with the grain size known), a bed that moves with the container, its centre of
    // mass moving less than static_bed_grains (rms, relative to the base) as in the
    // particle truth. The grey levels of such a bed change with the base's motion, so
    // they cannot say it.
    const bool bed_static_test = r.container_frame && o.grain_px > 0;
    if (ok)
      classify_column(cm, o, bed_static_test ? b.motion_rms : cm.motion_rms,
                      bed_static_test ? o.static_bed_grains * o.grain_px : o.static_motion);
    r.columns.push_back(cm);
  }
  r.min_segment_columns = o.min_segment_columns;
  r.segments = segment_columns(r.columns, o.min_segment_columns);
  return r;
}

bool bed_line_density_for_depth(double depth_d) {
  return std::isfinite(depth_d) && depth_d >= kLineDensityMinDepthD;
}

}  // namespace shakelab::vision
