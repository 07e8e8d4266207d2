#pragma once
// Temporal symmetry along the cell: where the bed moves with the period of the
// drive (period 1), with twice that period (period 2, subharmonic f/2), not in step
// at all (asynchronous), or not at all (static). See docs/symmetry.md.
//
// Geometry: the frame is cut into vertical columns of column_px pixels (x right,
// column 0 at the left edge; a remainder narrower than half a column joins the
// last column, a wider one is a narrower last column). Inside a column the
// pixels are averaged in blocks of column_px x row_bin_px; a column's "pixels" below
// are those blocks. Heights are in px measured upward (z up) from the bottom row of
// the analysed region; image rows grow downward.
//
// Streaming: frames are added one at a time; memory is O(columns x frames) scalars
// for the time signals plus a ring buffer of the last floor(2 tau) + 2 frames' blocks
// (tau = fps / shake_hz frames); frames themselves are never kept.
//
// Measures per column (tau = 1/f, not an integer number of frames: the frame tau
// earlier is interpolated linearly between the two frames around it):
//   S(L) = 1 - <|p(t) - p(t - L)|^2>_t / (2 sum_b var_t p_b)
// the stroboscopic similarity of the column's block vector p at lag L (the
// correlation coefficient of p(t) and p(t - L) about the time mean: 1 for a motion
// that repeats after L, ~0 for one that has decorrelated), for L = tau and 2 tau;
// motion_rms, the rms coherent (lag-1-frame) intensity change, which separates
// motion from sensor noise; and the Hann-windowed, detrended power spectrum of the
// column's surface height, centre-of-mass height and strip intensity (each
// normalised to unit power, then averaged), with the fractions of power in lines at
// f/2, f, 2f and the broadband remainder outside all lines k f/2 (k = 1..8).
//
// Granular beds (issue 16): when every frame comes with its base row (add(frame,
// depth, base_row_px)), heights are in the container frame and the per-column bed
// signals (solid fraction per row over a window of columns, smoothed over a grain;
// the dense-bed surface and the centre of mass below it) decide instead: S(tau),
// S(2 tau) and the line fractions are then those of the bed's centre of mass
// (SeriesMeasurer). Without base rows the block similarity decides, as above.
//
// Thread-safety: an analyser is used by one thread at a time; distinct analysers
// are independent.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "shakelab/vision/binarize.hpp"
#include "shakelab/vision/image.hpp"
#include "shakelab/vision/profile.hpp"

namespace shakelab::vision {

enum class TemporalClass : std::int8_t {
  kUndetermined = 0,  // the method cannot tell (see warnings)
  kStatic = 1,        // no motion above sensor noise
  kPeriod1 = 2,       // repeats after one drive period
  kPeriod2 = 3,       // repeats after two periods, not one, with an f/2 line
  kAsynchronous = 4,  // repeats after neither
};
const char* to_string(TemporalClass c);  // "undetermined", "static", "period-1", ...
// Name in a summary line: "period-2 wave", "asynchronous gas", "period-1 bed", ...
const char* describe(TemporalClass c);

struct SymmetryOptions {
  double fps = 0;        // recording rate, frames/s (required, > 0)
  double shake_hz = 0;   // drive frequency f, Hz; 0 = unknown: only the time signals
                         // are gathered (estimate f with estimate_drive_frequency and
                         // run again with it)
  int column_px = 8;     // column width, px (>= 1)
  int row_bin_px = 0;    // block height for the similarity, px; 0 = column_px, doubled
                         // while the ring buffer would exceed 64 MiB
  Strip region{};        // rows analysed [begin, end); empty = all rows
  Strip strip{};         // rows of the strip-intensity signal, inside region; empty = region
  BinarizeOptions binarize{};  // for surface and centre-of-mass heights
  // Surface: the row above which this fraction of the column's solid pixels lies
  // (a quantile, so a few gas particles above the bed do not move it much).
  double surface_quantile = 0.05;
  // Granular-bed signals (docs/symmetry.md, "Bed signals"). grain_px: the particle
  // diameter in px (0 = column_px), the length over which a column's solid-fraction
  // profile is smoothed in height. bed_window_px: the width over which a column's bed
  // signals are gathered, centred on the column (0 or <= column_px = the column
  // alone); a window of a few grains holds enough grains that one grain's jump
  // does not move the bed's centre of mass. dense_fraction: the dense-bed surface is
  // where the smoothed solid fraction, going up from the bed, first drops below
  // this fraction of the column's densest value.
  double grain_px = 0;
  double bed_window_px = 0;
  double dense_fraction = 0.5;
  // How a bed row is weighed (docs/symmetry.md, "Bed signals"): true = by -ln(1 - c), the number of grain cross-sections along the line of sight per px
  // of the row if grains overlap at random through the depth (Boolean model), with c
  // capped half a pixel below full (a fully covered row says only "at least
  // ln(2 W)" for a window W px wide). The depth-integrated picture saturates: grains
  // behind grains add no coverage, so a dense bed and the loose grains above it look
  // alike by coverage; the line density undoes that before the dense-bed rule and the
  // centre of mass. It assumes grains can lie behind one another at random: in a
  // cell about one grain deep a row's coverage is already its density, and a regular
  // monolayer's fully covered rows would outweigh its others. false (default) = by
  // the window's covered (solid) fraction c of the row, as the picture shows it.
  // `shakelab symmetry` and `patterns` choose true for cells at least 2 d deep: a
  // simulation file's recorded depth, a movie's --cell-depth-d
  // (bed_line_density_for_depth; docs/fidelity.md section 16).
  // bed_fill stays the covered fraction's maximum either way.
  bool bed_line_density = false;
  // Two-sided threshold for two species (steel darker, glass lighter than the
  // background): the background level is the mode of the region's histogram, and a
  // pixel is solid when it differs from it by more than the Otsu level of the
  // folded histogram |v - mode|. Applies with the Otsu method only.
  bool two_sided = false;
  // Decision rules (docs/symmetry.md explains each number).
  double min_periods = 10;           // fewer drive periods recorded: undetermined
  double min_frames_per_period = 4;  // fps below this x f: undetermined
  double static_motion = 0.005;      // motion_rms below this (fraction of full scale): static
  // A centre of mass whose coherent rms motion relative to the base is below this
  // fraction of a grain is static: the particle truth, and images in the container
  // frame with grain_px known (a bed moving with the container); images in the lab
  // frame use static_motion on the pixels.
  double static_bed_grains = 0.02;
  double similar = 0.6;              // S above this: "similar"
  double period2_gap = 0.2;          // period 2 needs S(2 tau) - S(tau) at least this
  double half_line = 0.1;            // ... and at least this fraction of power at f/2
  double drift_fraction = 0.02;      // spectral lines are +-(2 bins + this x frequency) wide
  int min_segment_columns = 3;       // shorter runs between two equal runs are absorbed
  double min_line_strength = 20;     // drive estimate: peak power / median power per line width
  // Throws shakelab::Error naming the field (CLI spelling where there is one).
  void validate() const;
};

// The bed weight a cell's depth calls for (SymmetryOptions::bed_line_density): true
// (the line-of-sight density) where grains can lie behind one another at random, i.e.
// a cell at least kLineDensityMinDepthD particle diameters deep (the study's Hele-Shaw
// cell is 5.5 d); false (the covered fraction) for a thinner, quasi-2D cell and for an
// unknown depth (NaN or not positive). The one rule for simulation files (the header's
// depth, sim::bed_line_density_for) and movies (--cell-depth-d); docs/fidelity.md 16.
inline constexpr double kLineDensityMinDepthD = 2;
bool bed_line_density_for_depth(double depth_d);

// The time signals, frame-major: value [frame * columns + column].
struct ColumnSignals {
  int columns = 0;
  std::int64_t frames = 0;
  std::vector<float> surface_px;    // bed-surface height, px above the region bottom
  std::vector<float> com_px;        // centre-of-mass height of the solid pixels, px
  std::vector<float> intensity;     // mean strip intensity, fraction of full scale
  // Bed signals, heights in px above the base (the container frame) when the frame's
  // base row is given to add(), else above the region bottom; gathered over the
  // column's bed window.
  std::vector<float> bed_surface_px;  // dense-bed surface (see dense_fraction)
  std::vector<float> bed_com_px;      // centre of mass of the solid pixels below the
                                      // dense-bed surface + half a grain
  std::vector<float> bed_fill;        // densest smoothed solid fraction of the column
};

// Measures of one scalar time series (a column's bed centre of mass, or a particle
// truth), the same definitions as the block similarity: S(L) = 1 - <(h(t) -
// h(t - L))^2>_t / (2 var h), t from floor(2 tau) + 1 on, h(t - L) interpolated;
// motion_rms = sqrt(lag-1 autocovariance) in the series' units; line fractions of
// the detrended Hann-windowed spectrum.
struct SeriesMeasures {
  double similarity_1 = 0, similarity_2 = 0;
  double motion_rms = 0;
  double power_half = 0, power_1 = 0, power_2 = 0, broadband = 0;
  bool varies = false;  // false: constant series (all measures 0)
};

// Measures series of one length at one rate and drive frequency. Holds an FFTW plan:
// not thread-safe; make it outside loops.
class SeriesMeasurer {
 public:
  SeriesMeasurer(std::int64_t frames, double fps, double shake_hz, double drift_fraction);
  ~SeriesMeasurer();
  SeriesMeasurer(const SeriesMeasurer&) = delete;
  SeriesMeasurer& operator=(const SeriesMeasurer&) = delete;
  // `power` (optional) receives the normalised power spectrum, bins 0..n/2.
  SeriesMeasures measure(const std::vector<double>& h, std::vector<double>* power = nullptr);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct ColumnMeasures {
  int begin_px = 0, end_px = 0;  // pixel columns [begin, end)
  TemporalClass cls = TemporalClass::kUndetermined;      // after segment clean-up
  TemporalClass raw_cls = TemporalClass::kUndetermined;  // from this column alone
  double confidence = 0;  // 0: on a decision boundary .. 1: far from every boundary
  double similarity_1 = 0, similarity_2 = 0;  // S(tau), S(2 tau)
  double motion_rms = 0;                      // fraction of full scale
  double power_half = 0, power_1 = 0, power_2 = 0, broadband = 0;  // fractions of power
  // The deciding measures above are those of the bed's centre of mass when the
  // container frame is known (SymmetryResult::container_frame), else those of the
  // grey-level blocks and the three lab-frame signals; both kinds are kept.
  double pixel_similarity_1 = 0, pixel_similarity_2 = 0;
  double bed_motion_px = 0;  // coherent rms motion of the bed centre of mass, px
};



struct Segment {
  TemporalClass cls = TemporalClass::kUndetermined;
  int first_column = 0, last_column = 0;  // inclusive
  int begin_px = 0, end_px = 0;           // [begin, end)
};

struct DriveEstimate {
  bool found = false;
  double shake_hz = 0;
  double line_strength = 0;  // peak power / median power per line width
  std::string note;          // why not found, or how it was found
};

struct SymmetryResult {
  double fps = 0;
  double shake_hz = 0;          // used (given or estimated); 0 if unknown
  bool shake_hz_estimated = false;
  bool shake_hz_from_base = false;  // the estimate is the base plate's measured motion (--follow-base)
  DriveEstimate drive;          // the estimate (when f was not given)
  std::int64_t frames = 0;
  double periods = 0;           // drive periods recorded
  double frames_per_period = 0;
  bool determined = false;      // false: every column is undetermined (see warnings)
  // true: every frame came with its base row, heights are in the box frame and the
  // bed's centre of mass decided; false: the grey-level blocks decided.
  bool container_frame = false;
  std::vector<std::string> warnings;
  std::vector<ColumnMeasures> columns;
  std::vector<Segment> segments;
  int min_segment_columns = 1;  // runs narrower than this are left out of summarize()
  // Spectrum map: combined normalised power per column, [column * bins + bin], for
  // frequency_hz[bin] from 0 up to min(Nyquist, 2.5 f).
  std::vector<double> frequency_hz;
  std::vector<float> spectrum;
};

// Per-column classification from the deciding measures in `m` (similarity_1/2,
// power_half, broadband; the rules of docs/symmetry.md): static when `motion` <
// `static_threshold` (images: motion_rms and static_motion; particles: the centre
// of mass's motion in px and static_bed_grains x the diameter in px).
void classify_column(ColumnMeasures& m, const SymmetryOptions& options, double motion, double static_threshold);

// Fraction of columns of `a` whose class equals that of `b` (same column count);
// columns undetermined in both count as agreeing. NaN when either is empty.
double class_agreement(const SymmetryResult& a, const SymmetryResult& b);

class SymmetryAnalyzer {
 public:
  // width, height: size of the frames that will be added. Throws shakelab::Error
  // for invalid options or a region/strip outside the frame.
  SymmetryAnalyzer(const SymmetryOptions& options, int width, int height);
  ~SymmetryAnalyzer();
  SymmetryAnalyzer(const SymmetryAnalyzer&) = delete;
  SymmetryAnalyzer& operator=(const SymmetryAnalyzer&) = delete;

  // One frame (same size every time), in time order at the constant rate fps.
  void add(ImageView<std::uint16_t> frame, int bit_depth);
  // The same, with the row of the base's top surface in this frame (continuous, rows
  // of `frame`, growing downward; NaN = not known): the bed signals are then heights
  // above the base, and rows below it are not bed. A base-plate detector or the
  // simulation file's box position supplies it.
  void add(ImageView<std::uint16_t> frame, int bit_depth, double base_row_px);
  // The same, with the row of the container's lid (its inner face, continuous, NaN =
  // not known or not in view) as well: rows at and above it (and 1 px of its soft
  // edge) are not bed either. The lid is container, not grains; left in, a column
  // whose grains are sparse would find its densest rows in the lid.
  void add(ImageView<std::uint16_t> frame, int bit_depth, double base_row_px, double lid_row_px);
  std::int64_t frames() const;
  int columns() const;
  int row_bin_px() const;  // block height used
  const ColumnSignals& signals() const;
  // Classification of the frames so far (may be called more than once).
  SymmetryResult finish() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Drive frequency from the signals averaged over all columns (coherent across the
// cell, so dominated by the base where the base is in view): the strongest spectral
// line with at least min_periods periods in the record. Not found when the line is
// weaker than min_line_strength. A movie whose only line is a subharmonic would be
// read as f = that line: a stated limitation.
DriveEstimate estimate_drive_frequency(const ColumnSignals& signals, double fps,
                                       const SymmetryOptions& options);

// Runs of equal class, after absorbing (1) runs shorter than min_segment_columns
// that lie between two runs of one class (a stray column), and (2) stretches of
// period-1, static or undetermined runs between two period-2 runs and narrower than
// the wider of them: the nodes of a standing wave, which move with the base only or
// too little to decide. (A genuinely period-1
// cluster between two wave segments, narrower than one of them, would be absorbed
// too: a stated limitation.)
// Updates cls in `columns` and returns the segments.
std::vector<Segment> segment_columns(std::vector<ColumnMeasures>& columns, int min_segment_columns);

// "period-2 wave for x in 52–100 d, asynchronous gas for x in 0–48 d" (in px when
// diameter_px <= 0), largest segments first; runs narrower than
// min_segment_columns are counted, not listed ("(and 1 narrower segment)").
std::string summarize(const SymmetryResult& result, double diameter_px);

namespace detail {
// vision::histogram's counts, computed faster (exposed for its test).
std::vector<std::uint64_t> fast_histogram(ImageView<std::uint16_t> image, int bit_depth);

// The dense-bed rule of the bed signals (docs/symmetry.md, "Bed signals") on one
// column window's profile: phi[y] >= 0 for rows y = 0..n-1 (top down, row n-1 just
// above the base), the base's top at continuous row zb; smoothed over g rows into
// s(y); fill = max s; surface: from the base up, the lowest row with s >= dense_fraction
// x fill, then the first gap of g rows below it; com: the phi-weighted mean height of
// the rows below surface + grain/2. Heights in px above zb. All zero when phi is 0.
// prefix and smooth are scratch (resized). Pure; exposed for the bed-signal bench.
struct DenseBed {
  double fill = 0, surface_px = 0, com_px = 0;
};
DenseBed dense_bed(const double* phi, int n, double zb, int g, double grain, double dense_fraction,
                   std::vector<double>& prefix, std::vector<double>& smooth);
// phi smoothed over g rows into smooth (zero outside [0, n)); returns its maximum,
// dense_bed's fill. prefix and smooth are scratch (resized).
double smooth_rows(const double* phi, int n, int g, std::vector<double>& prefix, std::vector<double>& smooth);
}  // namespace detail

}  // namespace shakelab::vision
