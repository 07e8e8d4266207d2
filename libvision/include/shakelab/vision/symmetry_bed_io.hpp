#pragma once
// HDF5 output of the granular-bed part of the temporal-symmetry analysis (issue 16):
// the bed signals and the per-column measures that sit beside the ones the
// /symmetry writer stores. Layout: docs/formats.md, "Temporal symmetry".
#include <string>

#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/symmetry.hpp"

namespace shakelab::vision {

// Writes, under `group` (e.g. "/symmetry", which must exist, as must group +
// "/signals"): pixel_similarity_1, pixel_similarity_2, bed_motion_px (per column),
// signals/bed_surface_height_px, signals/bed_com_height_px, signals/bed_fill
// (frame x column), and the attributes grain_px, bed_window_px, dense_fraction,
// two_sided, static_bed_grains, base_frame ("box" when the base row was given
// per frame, else "region bottom"). Throws shakelab::Error on an HDF5 failure.
void write_bed_measures(H5Writer& h5, const std::string& group, const SymmetryResult& result,
                        const ColumnSignals& signals, const SymmetryOptions& options, bool base_given);

}  // namespace shakelab::vision
