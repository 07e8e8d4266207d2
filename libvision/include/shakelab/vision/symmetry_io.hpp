#pragma once
// The temporal-symmetry file (docs/formats.md, "Temporal symmetry"): its writer and a
// reader of the per-column classes and segments. Every dataset written here is
// described in formats.md.
#include <cstdint>
#include <string>
#include <vector>

#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/symmetry.hpp"

namespace shakelab::vision {

// What the file records besides the result and options.
struct SymmetryFileInfo {
  double particle_diameter_px = 0;  // > 0: extents also in diameters
  std::string summary;              // the summary line (summarize())
  bool complete = true;             // false: an interrupted run
  std::int64_t frames_lost = 0;     // frames lost to a truncated video
  int row_bin_px = 0;               // similarity block height used (SymmetryAnalyzer::row_bin_px())
  std::string roi;                  // "x,y,w,h", or "" for the full frame
};

// Writes /symmetry/... (groups, datasets, attributes) into an open file.
void write_symmetry(H5Writer& h5, const SymmetryResult& r, const ColumnSignals& signals,
                    const std::vector<std::int64_t>& frame_index, const SymmetryOptions& options,
                    const SymmetryFileInfo& info);

struct SymmetryFile {
  std::vector<float> x_px;
  std::vector<std::int32_t> column_begin_px, column_end_px;
  std::vector<TemporalClass> cls;
  std::vector<TemporalClass> segment_cls;
  std::vector<std::int32_t> segment_begin_px, segment_end_px;
  std::string summary;
  double fps = 0, shake_hz = 0;
  bool complete = true;
};
// Throws Error naming the file when it is not a symmetry file.
SymmetryFile read_symmetry(const std::string& path);

}  // namespace shakelab::vision
