#pragma once
// Writing a pattern labelling (/patterns/..., docs/formats.md "Pattern labels").
#include <string>

#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/patterns.hpp"

namespace shakelab::vision {

// Writes /patterns (columns, segments, rolls, profiles, summary, reasons and the
// options as attributes). diameter_px > 0 adds the *_d datasets. Throws
// shakelab::Error naming the file on an HDF5 failure.
void write_patterns(H5Writer& h5, const PatternResult& result, const ColumnProfiles& profiles,
                    const PatternOptions& options, const std::string& summary);

}  // namespace shakelab::vision
