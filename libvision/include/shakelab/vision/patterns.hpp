#pragma once
// Pattern labels along the cell (issue 11, docs/patterns.md): per column, the
// study's names (solid bed, bouncing bed, undulatory wave, Leidenfrost state, gas,
// cluster, convection), with a confidence and the measures that decided, then
// segments, the whole-run name ("UW+Gas", "partial convection (2 rolls + LS)") and
// the convection rolls.
//
// The kernel decides from three ingredients that other analyses make:
//  * the temporal class of each column (SymmetryAnalyzer's public result: class,
//    drive periods recorded, frames per period) and its surface-height signals
//    (for the standing wave's nodes);
//  * the time-averaged vertical solid-fraction profile of each column in the
//    container's frame (heights above the base), with the floating fraction and the
//    container-frame motion of the column's centre of mass, gathered from binary
//    frames by ColumnProfileAccumulator;
//  * optionally, a time-mean velocity field (PIV mean field, or the simulation's
//    coarse-grained /sim/fields) on a regular grid, for convection rolls.
//
// Geometry: columns as in symmetry.hpp (x right, px from the left edge of the
// analysed frame). Heights z in px above the base's top surface, z up (image rows
// grow downward: z = base_row - row). Velocities in px/s, x right, z up.
//
// Pure: no I/O. Thread-safety: an accumulator is used by one thread at a time; the
// free functions are reentrant.
#include <cstdint>
#include <string>
#include <vector>

#include "shakelab/vision/image.hpp"
#include "shakelab/vision/profile.hpp"
#include "shakelab/vision/symmetry.hpp"

namespace shakelab::vision {

enum class PatternLabel : std::int8_t {
  kUndetermined = 0,
  kSolid = 1,        // dense, moves with the container (no take-off)
  kBouncing = 2,     // dense, takes off, moves as one body: period 1, or period 2 without a node (BB)
  kWave = 3,         // dense, period 2, a standing wave with at least one node (UW)
  kLeidenfrost = 4,  // dense layer floating on a dilute layer at the base (LS)
  kGas = 5,          // dilute
  kCluster = 6,      // dense, neither period 1 nor 2, not floating
  kConvection = 7,   // inside the extent of a convection roll of the mean flow
};
// "undetermined", "solid", "BB", "UW", "LS", "gas", "cluster", "convection"
const char* to_string(PatternLabel l);
// "solid bed", "bouncing bed", "undulatory wave", "Leidenfrost state", ...
const char* describe(PatternLabel l);
// The `codes` attribute text: "0 undetermined, 1 solid, 2 BB, ...".
std::string pattern_codes();

// Column edges [begin, end) px for a frame width and column width, by the rule of
// symmetry.hpp (a remainder narrower than half a column joins the last column).
std::vector<std::pair<int, int>> column_edges(int width_px, int column_px);

// Container-frame statistics of each column, time-averaged over the frames that
// had the base in view.
struct ColumnProfiles {
  int columns = 0;
  int bins = 0;                   // height bins, bin 0 touching the base
  double bin_px = 0;              // bin height
  std::vector<std::pair<int, int>> edges;  // column [begin, end) px
  std::vector<double> fraction;   // [column * bins + bin]: mean solid fraction (0..1)
  // With ProfileAccumulatorOptions::line_density: [column * bins + bin], the time
  // mean of each frame's line-of-sight density -ln(1 - c) (grain cross-sections a
  // line of sight crosses; proportional to the volume fraction for grains placed at
  // random through the depth). Empty otherwise.
  std::vector<double> line_density;
  // With line_density and frames_per_period: [column], the densest 1 d window of the
  // line density -ln(1 - c) of the coverage c averaged by drive phase over two periods
  // (kProfilePhaseBins bins, so a period-2 bed is resolved too), averaged over the
  // phase bins: the density of the column's densest layer where it is at each phase.
  // A bed that flies is dense in every phase bin although its time-mean profile is
  // smeared over its flight; a dilute gas stays dilute, with less of the upward bias
  // of a per-frame maximum. A diagnostic (no label uses it; docs/fidelity.md 21.2).
  // Empty otherwise.
  std::vector<double> phase_peak_line_density;
  // Fraction of frames in which the column's dense layer (see layer_fraction and
  // line_density of the accumulator) had its bottom at least min_gap_d above the base.
  std::vector<double> floating;
  // Fraction of frames in which the column had a dense layer at all.
  std::vector<double> dense_frames;
  std::vector<double> com_mean_px, com_sd_px;  // centre of mass of solid pixels above base
  std::int64_t frames = 0;            // frames added
  std::int64_t frames_with_base = 0;  // of which had the base in view
};

struct ProfileAccumulatorOptions {
  int column_px = 8;              // as SymmetryOptions::column_px
  Strip region{};                 // rows analysed, as SymmetryOptions::region (empty = all)
  double bin_px = 0;              // height bin; 0 = half a particle diameter
  double diameter_px = 5;         // particle diameter (> 0)
  double max_height_d = 0;        // profile height in d; 0 = the analysed rows
  // A frame's dense layer: the lowest height where the column's solid fraction,
  // averaged over one diameter of height, reaches layer_fraction (a packed layer
  // projects to ~0.9, one gas grain in a 2 d x 1 d window to 0.39).
  double layer_fraction = 0.5;
  double min_gap_d = 1.0;         // its bottom this far above the base: floating
  // Depth-aware Leidenfrost measures for a cell grains can lie behind one another in
  // (SymmetryOptions::bed_line_density; PatternAnalyzer copies it from there). The
  // picture of a deep cell saturates: through the study's 5.5 d a gas of volume
  // fraction 0.08 already covers half a window, and a layer of 0.33 covers 0.93, so
  // coverage makes a gas "dense" and flattens the density inversion (docs/fidelity.md
  // 12.1, 20). On: each frame's bins are turned into the line-of-sight density
  // -ln(1 - c) (c capped half a pixel below full, as the symmetry's bed weight), whose
  // ratios are ratios of volume fraction; a frame's dense layer still needs a 1 d
  // window reaching layer_fraction in coverage, but its bottom is the lowest 1 d
  // window whose line density reaches kLayerEdgeFraction of the frame's densest
  // window (the layer's half-density edge), and the inversion is taken on the
  // time-mean line density. Off (default): coverage throughout, as a thin cell shows it.
  bool line_density = false;
  // Frames per drive period (fps / drive frequency; PatternAnalyzer sets it): with
  // line_density, the profiles are also kept by drive phase for
  // ColumnProfiles::phase_peak_line_density. 0: not.
  double frames_per_period = 0;
  // PatternAnalyzer: two species on a grey background (steel darker, glass lighter,
  // as the renderer draws them): a pixel is solid when it differs from the
  // background level (the histogram's mode) by more than the Otsu level of the
  // folded histogram |v - mode|. Off: the symmetry's threshold options.
  bool two_sided = false;
  void validate() const;          // throws shakelab::Error naming the field
};

// With line_density: a frame's dense layer starts at the lowest 1 d window whose
// line-of-sight density reaches this fraction of the frame's densest 1 d window (the
// half-density edge of the layer; in coverage the thin-cell default layer_fraction
// 0.5 likewise sits about half-way up to a packed layer's ~0.9).
inline constexpr double kLayerEdgeFraction = 0.5;
// Phase bins over two drive periods for ColumnProfiles::phase_peak_line_density:
// 16 resolve a flight of a fraction of a period at the study's 20-50 frames per period.
inline constexpr int kProfilePhaseBins = 16;

// Gathers ColumnProfiles from binary frames (255 = solid) and the row of the base's
// top surface in each frame (continuous, rows of the frame; NaN or outside the
// frame: the base is not in view and the frame is not counted).
class ColumnProfileAccumulator {
 public:
  ColumnProfileAccumulator(const ProfileAccumulatorOptions& options, int width, int height);
  void add(ImageView<std::uint8_t> binary, double base_row_px);
  // The same from grey levels with the threshold applied inline (no binary image
  // is made): a pixel is solid when its value is < lo or > hi.
  void add(ImageView<std::uint16_t> frame, double lo, double hi, double base_row_px);
  ColumnProfiles result() const;

 private:
  bool phase_resolved() const { return opt_.line_density && opt_.frames_per_period > 0; }
  // Height bins in one particle diameter: the window of a dense layer.
  int window_bins() const;
  template <class Count>
  void accumulate(int width, int height, const Count& count, double base_row_px);
  ProfileAccumulatorOptions opt_;
  int width_, height_;
  ColumnProfiles acc_;
  std::vector<double> com_sum_, com_sq_, com_frames_, weight_frames_, line_sum_;
  // [(phase * columns + column) * bins + bin] and [phase * bins + bin]
  std::vector<double> phase_cover_sum_, phase_weight_;
  std::vector<std::int64_t> floating_, dense_;
  std::vector<double> frame_profile_;
};

// A time-mean velocity field on a regular grid: x_px ascending (columns), z_px
// ascending (heights above the base's rest position, z up). vx, vz [iz * nx + ix] in
// px/s; valid[iz * nx + ix] = 0 where the mean is unknown (masked, never occupied).
struct MeanFlow {
  std::vector<double> x_px, z_px;
  std::vector<float> vx, vz;
  std::vector<std::uint8_t> valid;
  int nx() const { return static_cast<int>(x_px.size()); }
  int nz() const { return static_cast<int>(z_px.size()); }
  bool empty() const { return x_px.empty(); }
};

struct Roll {
  double x_px = 0, z_px = 0;       // centre (vorticity extremum)
  double begin_px = 0, end_px = 0; // extent along x (zero crossings of the column vorticity)
  double vorticity_hz = 0;         // column-mean vorticity at the centre, 1/s (> 0: counter-clockwise, x right z up)
  double strength_px2_s = 0;       // circulation: column vorticity integrated over the extent x height, px^2/s
  bool counter_clockwise() const { return vorticity_hz > 0; }
};

struct RollResult {
  bool given = false;       // a field was given
  bool determined = false;  // false: see reason
  std::string reason;
  double divergence_ratio = 0;  // rms divergence / rms vorticity over valid cells
  double rms_speed_px_s = 0;    // rms speed of the mean field
  std::vector<Roll> rolls;      // left to right
  // The level a roll's column-vorticity extremum had to reach: max(roll_fraction x
  // the largest |Omega|, 3 x rms column-mean divergence), 1/s.
  double significant_hz = 0;
  // Per column of the field's grid: x and the rms speed of the mean flow over its
  // valid cells, px/s. Where rolls were counted, a floating layer (LS by its profile)
  // is convection in columns at least roll_fraction x the fastest column's speed: the
  // study's convection rolls turn the density-inverted bed over (their jets as well as
  // their centres move), its Leidenfrost state is a still floating layer.
  std::vector<double> column_x_px, column_speed_px_s;
};

struct PatternOptions {
  double diameter_px = 5;          // particle diameter (> 0)
  double min_periods = 10;         // fewer drive periods: undetermined
  double min_frames_per_period = 4;
  double min_base_fraction = 0.5;  // base in view in fewer frames: undetermined
  // Defaults measured on the labelled kinematic cases (docs/patterns.md).
  double dense_fraction = 0.3;     // peak of the mean profile at least this: dense
  double inversion_depth = 0.7;    // LS: 1 - (min below the peak) / peak at least this
  double floating_fraction = 0.75; // LS: dense layer off the base in this share of frames
  double solid_motion_d = 0.1;     // com s.d. (container frame) below this: solid, not BB
  // Rolls: the mean flow must be faster than this (diameters per drive period, rms),
  double min_flow_d_per_period = 0.05;
  // its rms divergence below this fraction of its rms vorticity (else: noise),
  double max_divergence_ratio = 0.5;
  // and a roll's column vorticity extremum at least this fraction of the largest.
  double roll_fraction = 0.25;
  int min_segment_columns = 3;     // shorter runs between two equal runs are absorbed
  void validate() const;           // throws shakelab::Error naming the field
};

struct ColumnPattern {
  int begin_px = 0, end_px = 0;
  PatternLabel label = PatternLabel::kUndetermined;  // after segment clean-up
  PatternLabel raw_label = PatternLabel::kUndetermined;
  double confidence = 0;           // 0 on a decision boundary .. 1 far from all
  TemporalClass temporal = TemporalClass::kUndetermined;
  double peak_fraction = 0;        // max of the mean profile
  double peak_height_px = 0;       // its height above the base
  // 1 - min below the peak (above 0.5 d) / peak, of the time-mean line density
  // where the profiles have one (ProfileAccumulatorOptions::line_density), else of
  // the time-mean solid fraction.
  double inversion = 0;
  double floating = 0;             // share of frames with a floating dense layer
  double dense_frames = 0;         // share of frames with a dense layer at all
  double com_sd_px = 0;            // container-frame s.d. of the centre of mass
  double wave_amplitude_px = 0;    // signed f/2 amplitude of the surface (UW nodes)
  std::string reason;              // why undetermined (empty otherwise)
};

struct PatternSegment {
  PatternLabel label = PatternLabel::kUndetermined;
  int first_column = 0, last_column = 0;
  int begin_px = 0, end_px = 0;
  int nodes = 0;            // UW: nodes of the standing wave inside the segment
  double wavelength_px = 0; // UW: 2 x mean node spacing (0 with fewer than 2 nodes)
  std::vector<double> node_x_px;
  // BB: most of its columns are period-2 but the segment has no node (a flat
  // period-doubled bed; a period-2 segment with a node is a UW).
  bool period_doubled = false;
};

struct PatternResult {
  bool determined = false;
  std::vector<std::string> reasons;  // why (some) columns are undetermined
  std::vector<ColumnPattern> columns;
  std::vector<PatternSegment> segments;
  RollResult rolls;
  std::string name;   // "UW+Gas", "convection (2 rolls)", "undetermined", ...
  double width_px = 0;
  int min_segment_columns = 1;  // narrower runs are counted, not listed, in summarize()
};

// Labels from symmetry's result and signals, the container-frame profiles (same
// columns; throws shakelab::Error if they differ) and an optional mean flow (empty =
// none).
PatternResult label_patterns(const SymmetryResult& symmetry, const ColumnSignals& signals,
                             const ColumnProfiles& profiles, const MeanFlow& flow,
                             const PatternOptions& options, double shake_hz);

// Rolls of a mean flow (exposed for tests): column-mean vorticity Omega(x) of the
// valid cells, its alternating-sign extrema and their extents.
RollResult find_rolls(const MeanFlow& flow, const PatternOptions& options, double shake_hz);

// The whole analysis in one streaming object: frames go to a SymmetryAnalyzer and,
// binarized with the symmetry's threshold options, to a ColumnProfileAccumulator
// with the same columns. Not thread-safe.
struct PatternAnalysisOptions {
  SymmetryOptions symmetry;           // fps, shake_hz (> 0 required), columns, region, threshold
  ProfileAccumulatorOptions profile;  // column_px and region are taken from symmetry
  PatternOptions patterns;
};

class PatternAnalyzer {
 public:
  PatternAnalyzer(const PatternAnalysisOptions& options, int width, int height);
  // base_row_px: row of the base's top surface in this frame (NaN: not known).
  void add(ImageView<std::uint16_t> frame, int bit_depth, double base_row_px);
  // The same with the lid's row (SymmetryAnalyzer::add: rows at and above it are not
  // bed in the temporal classes' signals; NaN = not known).
  void add(ImageView<std::uint16_t> frame, int bit_depth, double base_row_px, double lid_row_px);
  std::int64_t frames() const { return symmetry_.frames(); }
  const SymmetryAnalyzer& symmetry() const { return symmetry_; }
  ColumnProfiles profiles() const { return profiles_.result(); }
  // Labels of the frames so far; flow may be empty.
  PatternResult finish(const MeanFlow& flow, SymmetryResult* symmetry_out = nullptr) const;

 private:
  PatternAnalysisOptions opt_;
  SymmetryAnalyzer symmetry_;
  ColumnProfileAccumulator profiles_;
  Image<std::uint8_t> binary_;
};

// "UW+Gas: UW x = 45–100 d (55 %), gas x = 0–45 d (45 %)" (px when diameter <= 0),
// largest first; runs narrower than min_segment_columns (mixed columns at a boundary
// or a wall) are counted, not listed.
std::string summarize(const PatternResult& result, double diameter_px);

}  // namespace shakelab::vision
