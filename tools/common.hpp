#pragma once
// Pieces every shakelab subcommand shares: the input options (movie, frame range,
// ROI, rate), opening the input, and provenance for output files.
#include <CLI/CLI.hpp>
#include <cmath>
#include <memory>
#include <string>

#include "shakelab/sim/render.hpp"
#include "shakelab/vision/binarize.hpp"
#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/hdf5_io.hpp"

namespace shakelab::tools {

// The process's command line, for provenance (set once in main).
const std::string& command_line();
void set_command_line(int argc, const char* const* argv);

struct InputOptions {
  std::string path;
  std::string frames;  // "START:STOP[:STEP]"
  std::string roi;     // "x,y,w,h"
  double fps = 0;
  int bit_depth = 0;   // override of the stored depth (e.g. 12 for 12-bit in 16-bit TIFF)
  bool allow_truncated = false;
  bool quiet = false;
  std::string channel = "luma";  // colour input: luma, r, g or b (issue 13)
  sim::RenderOptions render;  // used when the input is a simulation file (--render-...)
  vision::SourceOptions to_source_options() const;
};

// Registers MOVIE (positional, required unless `positional_optional`) and the
// shared options on a subcommand.
void add_input_options(CLI::App* cmd, InputOptions& opt, bool positional_optional = false);
// The renderer's settings as --render-... options, in their own help group.
void add_render_options(CLI::App* cmd, sim::RenderOptions& opt);
void add_binarize_options(CLI::App* cmd, vision::BinarizeOptions& opt, std::string& method);

// --bed-weight auto|line|coverage and --cell-depth-d of `symmetry` and `patterns`
// (docs/symmetry.md, "Bed signals"): how the bed signals weigh a row
// (vision::SymmetryOptions::bed_line_density).
struct BedWeightOptions {
  std::string weight = "auto";
  std::string cell_depth_d;  // as typed
  bool cell_depth_given = false;  // an empty value is given, and refused
};
struct BedWeightChoice {
  bool line_density = false;
  double cell_depth_d = std::nan("");  // the depth auto decides by; NaN = unknown
  std::string depth_source;  // "given", "simulation file", "movie metadata", "camera sidecar" or "" (unknown)
};
void add_bed_weight_options(CLI::App* cmd, BedWeightOptions& opt, const std::string& signals);
// header: the simulation file's, null for a movie. auto takes line where the cell is
// at least vision::kLineDensityMinDepthD diameters deep: a simulation file's recorded
// depth, a rendered movie's (an HDF5 stack's /frames cell_depth_d, else the
// cell_depth_d line of the camera sidecar NAME_camera.txt beside the movie), a
// movie's --cell-depth-d; coverage for a movie without one. Throws naming
// --cell-depth-d for a value that is not a positive finite number, or that differs
// from a recorded depth by more than 1 %, and naming the sidecar for a bad depth in it.
BedWeightChoice choose_bed_weight(const BedWeightOptions& opt, const sim::SimHeader* header, const std::string& path);
// bed_weight (and cell_depth_d, cell_depth_source where the depth is known) on group g.
void write_bed_weight_attrs(vision::H5Writer& h5, const std::string& g, const BedWeightChoice& c);

// Opens the input. Movies, image sequences and HDF5 stacks are read directly, and a
// simulation file (HDF5 with /sim/species) is rendered on the fly (sim::RenderedSource);
// the analysis code downstream sees only a FrameSource.
std::unique_ptr<vision::FrameSource> open_input(const InputOptions& opt);

vision::Provenance provenance_for(const vision::FrameSource& src);

// Replaces the extension of `path` with `suffix` (e.g. "_mean.csv").
std::string sibling(const std::string& path, const std::string& suffix);

// Median background over `frames` frames spread evenly over the selected range.
vision::Image<std::uint16_t> median_background(const InputOptions& in, int frames, bool quiet);

// Each subcommand registers itself here (one file per command).
void add_info_command(CLI::App& app);
void add_base_command(CLI::App& app);  // issue 13
void add_binarize_command(CLI::App& app);
void add_profile_command(CLI::App& app);
void add_synth_bed_command(CLI::App& app);
void add_symmetry_command(CLI::App& app);
void add_patterns_command(CLI::App& app);  // issue 11
// libpiv commands
void add_piv_command(CLI::App& app);
void add_piv_synth_command(CLI::App& app);
void add_piv_eval_command(CLI::App& app);
// libsim commands
void add_simulate_command(CLI::App& app);
void add_segregation_command(CLI::App& app);
// renderer commands (issue 5)
void add_render_command(CLI::App& app);
void add_compare_command(CLI::App& app);
void add_sweep_command(CLI::App& app);          // issue 12 (sweep, sweep-task)
void add_phase_diagram_command(CLI::App& app);  // issue 12

}  // namespace shakelab::tools
