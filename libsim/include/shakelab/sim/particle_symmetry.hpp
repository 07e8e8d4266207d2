#pragma once
// Temporal symmetry from the particles of a simulation file: the truth that the
// image analysis (vision::SymmetryAnalyzer) of the same file's rendered frames is
// judged against, column by column. See docs/symmetry.md, "Truth from particles".
//
// For each image column, the centre-of-mass height of the particles whose centres
// lie in a window of x centred on the column (window_d diameters wide, at least the
// column) and in its dense bed (below the first gap of a grain where the particles'
// height density drops below dense_fraction of its largest value: the particles'
// version of the image's dense-bed surface, so that a sparse gas above does not
// count), in the box's frame (z - box_z), in px of the camera; then the same
// measures as the image's bed signal (vision::SeriesMeasurer: S(tau), S(2 tau),
// f/2, f, 2f line fractions, coherent motion), the same classification
// (vision::classify_column) and segment clean-up (vision::segment_columns).
//
// Thread-safety: functions are pure apart from reading the SimFile (not safe for
// concurrent use, see sim_file.hpp).
#include <cstdint>
#include <utility>
#include <string>
#include <vector>

#include "shakelab/sim/render.hpp"
#include "shakelab/sim/sim_file.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/symmetry.hpp"

namespace shakelab::sim {

struct ParticleSymmetryOptions {
  // Width of the x window per column, particle diameters. 5 d holds ~ 5 x 5.5 x 3 =
  // 80 grains of a 3-layer bed in a 5.5 d deep cell, so that one grain flying 60 d
  // above the bed moves the centre of mass by < 1 d (the bins of the shared
  // sim_uw_period2 case's SOURCE.md).
  double window_d = 5;
  // x offset of the analysed frames in the rendered frame (the ROI's x), px.
  double roi_x_px = 0;
  void validate() const;  // throws shakelab::Error naming the field
};

struct ParticleSymmetry {
  vision::SymmetryResult result;  // columns as the image's (extents copied), classes from particles
  int columns = 0;
  std::int64_t frames = 0;
  // [frame * columns + column], heights above the base, px: the centre of mass of
  // the window's dense bed (deciding; defined as the image's bed signal, see
  // particle_symmetry.cpp) and of all its particles (gas included).
  std::vector<float> com_px, com_all_px;
  std::vector<std::int32_t> count;  // [frame * columns + column], particles in the window
  double window_px = 0;
};

// `columns`: the image analysis's columns (only begin_px/end_px are read);
// `frame_index`: the snapshot of each analysed frame. Throws shakelab::Error for a
// frame index outside the file or invalid options.
ParticleSymmetry particle_symmetry(const SimFile& file, const Camera& camera,
                                   const std::vector<vision::ColumnMeasures>& columns,
                                   const std::vector<std::int64_t>& frame_index,
                                   const vision::SymmetryOptions& symmetry, const ParticleSymmetryOptions& options);

// Writes the truth beside the image analysis under `group` (e.g.
// "/symmetry/particles"; docs/formats.md), with `agreement` (fraction of columns
// whose image class equals the particles' class) as an attribute.
void write_particle_symmetry(vision::H5Writer& h5, const std::string& group, const ParticleSymmetry& truth,
                             double agreement);

// Pixel columns [first, second) of the frame that lie inside the cell, between the
// side walls' inner faces: the walls move with the box and fill every row of their
// columns, so they are not bed and are left out of the symmetry analysis.
std::pair<int, int> cell_columns_px(const Camera& camera, const SimHeader& header);

// Image analysis and particle truth of one simulation file, as `shakelab symmetry`
// does for it: frames rendered with `render`, analysed in the box frame (base row
// from box_z_m); in `symmetry`, fps and shake_hz 0 = the file's, grain_px 0 = the
// camera's diameter, bed_window_px 0 = bed_window_d diameters, and two_sided is
// switched on when the file holds both species and the render is not binary.
struct SimulationSymmetry {
  vision::SymmetryOptions options;  // as used
  vision::SymmetryResult image;
  vision::ColumnSignals signals;
  ParticleSymmetry truth;
  double agreement = 0;  // vision::class_agreement(image, truth.result)
  double diameter_px = 0;
};
// The bed weight for a simulation file's rendered frames: vision::
// bed_line_density_for_depth of the cell's depth in particle diameters,
// box_depth_m / particle_diameter_m (false where the diameter is not positive).
inline constexpr double kLineDensityMinDepthD = vision::kLineDensityMinDepthD;
// The cell's depth in particle diameters; NaN where the header's diameter is not positive.
double cell_depth_d(const SimHeader& header);
bool bed_line_density_for(const SimHeader& header);

// mask_lid: the lid's row is passed to the analyser (rows at and above it are not
// bed); false only to compare with the analysis before the lid was masked.
SimulationSymmetry analyse_simulation(const std::string& path, const RenderOptions& render,
                                      vision::SymmetryOptions symmetry, double bed_window_d = 5,
                                      const ParticleSymmetryOptions& truth = {}, bool mask_lid = true);

}  // namespace shakelab::sim
