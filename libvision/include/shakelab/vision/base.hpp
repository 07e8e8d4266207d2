#pragma once
// The container in the picture: the vibrating base plate (its top surface, found
// to sub-pixel precision in every frame), the static side walls, and a sinusoidal
// fit of the base motion that measures the drive (amplitude, frequency, phase, Γ).
//
// Geometry: image rows grow downward; a pixel row i covers [i, i + 1), so a base
// surface at row_px = 100.25 leaves a quarter of row 100 above the plate. Lab z
// grows upward, so a base that rises has a smaller row_px.
//
// Method (docs/base.md):
//  * Walls: the column boundaries where, over most rows, the horizontal intensity
//    step has one sign and exceeds the noise threshold (particles never line up
//    over the whole height; a wall face does). The innermost such boundary on each
//    side of the frame centre is the wall's inner face.
//  * Base, coarse: between the walls, rows are "flat" when almost no horizontal
//    step exceeds the noise threshold (a plate has no texture; rows crossing
//    particles have). Every run of at least min_plate_rows flat rows is a plate
//    candidate; its top is scored by the fraction of columns whose intensity three
//    rows above differs from the plate's (contrast) plus the texture of the rows
//    above (granular material rests on the base, not on the plate's underside or
//    the lid). The best-scoring candidate with contrast >= min_contrast_fraction wins.
//  * Base, sub-pixel: per column, the plate's area coverage of the rows around the
//    edge is (I - A) / (P - A), with P the plate's intensity below and A the
//    intensity above in that column; the surface is the full-plate row minus the
//    summed coverage. Columns whose profile is not a clean A -> P step (a particle
//    edge in the way, A too close to P) are dropped, and the median over the
//    remaining columns is the row. Lighting gradients cancel because P and A are
//    taken per column.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "shakelab/vision/image.hpp"

namespace shakelab::vision {

struct BaseOptions {
  // Minimum thickness of the plate visible in the frame, in rows. Default 4: the
  // sub-pixel step needs two full plate rows below the partial one, and a 3-row
  // lid (the renderer's default) must not look like a plate.
  int min_plate_rows = 4;
  // A row is flat when fewer than this fraction of its columns have a horizontal
  // step above the noise threshold. Default 0.1.
  double max_flat_texture = 0.1;
  // The plate must differ from what lies above it (3 rows up) in at least this
  // fraction of the columns. A plate differs from the background and from the
  // particles alike (measured 0.94 and more on the kinematic and rendered test
  // movies), a "floor" of background level under resting particles only where
  // particles are (0.5 in the same movie without its plate). Default 0.8.
  double min_contrast_fraction = 0.8;
  // Granular material rests on the base: the rows 3..10 above a candidate must have
  // steps above the noise threshold in at least this fraction of the columns (on
  // average). This rejects the plate's underside and the lid's, which have a flat
  // band above them. Default 0.02. An empty container's base is therefore not found.
  double min_texture_above = 0.02;
  // Tracking: when > 0 and a previous row is known, only candidates within this many
  // px of it are considered. 0 = search the whole frame. Default 0.
  double max_step_px = 0;
  // Throws Error naming the field, the value and the rule.
  void validate() const;
};

// Inner faces of the side walls. left_px is the first column inside the cell,
// right_px one past the last; without a wall on a side they are 0 / width.
struct Walls {
  bool left_found = false, right_found = false;
  int left_px = 0, right_px = 0;
};

// Static side walls of one frame (or of a temporal mean). Pixels as float, any scale.
Walls detect_walls(ImageView<float> image);

// Base of one frame.
struct BaseRow {
  bool found = false;
  double row_px = 0;         // continuous row of the base's top surface
  int columns_used = 0;      // columns that gave a clean edge (sub-pixel step)
  double contrast = 0;       // |P - A| median over those columns, image units
  double contrast_fraction = 0;  // columns where the plate differs from 3 rows above
  std::string reason;        // why not found
};

// Finds the base between the walls. `previous_row_px` (NaN = none) restricts the
// search when options.max_step_px > 0. Pure: no I/O.
BaseRow detect_base(ImageView<float> image, const Walls& walls, const BaseOptions& options,
                    double previous_row_px = std::numeric_limits<double>::quiet_NaN());

// row(t) = offset_px + amplitude_px sin(2 pi frequency_hz t + phase_rad), least
// squares. amplitude_px >= 0 and phase_rad in (-pi, pi]. With rows growing
// downward, a base z(t) = A sin(2 pi f t) appears as phase pi.
struct SineFit {
  bool ok = false;
  double amplitude_px = 0, frequency_hz = 0, phase_rad = 0, offset_px = 0;
  double residual_px = 0;  // RMS of the fit's residuals
  std::string reason;      // why not ok
};
// Fits the samples whose row is finite. The frequency is started at the highest
// peak of a zero-padded periodogram (or at f_guess_hz when > 0) and refined by
// Gauss-Newton on all four parameters. Needs at least 8 samples and more than one
// period's worth of distinct times; otherwise ok = false with the reason.
SineFit fit_sine(const std::vector<double>& time_s, const std::vector<double>& row_px, double f_guess_hz = 0);

// Γ = 4 pi^2 A f^2 / g with A in metres.
double drive_gamma(double amplitude_m, double frequency_hz, double gravity_m_s2 = 9.81);

}  // namespace shakelab::vision
