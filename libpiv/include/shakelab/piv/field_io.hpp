#pragma once
// Reading and writing PIV fields (docs/formats.md, section PIV).
#include <cstdint>
#include <string>
#include <vector>

#include "shakelab/piv/field.hpp"
#include "shakelab/vision/hdf5_io.hpp"

namespace shakelab::piv {

// Writes /piv/x, /piv/y [ny, nx]; the caller appends /piv/u, /piv/v ... per pair.
void write_grid(vision::H5Writer& h5, const VectorField& f);
// A whole single-field file (used for truth files and single pairs):
// /piv/x, /piv/y [ny, nx], /piv/u, /piv/v, /piv/flag, /piv/peak_ratio [1, ny, nx].
void write_field(vision::H5Writer& h5, const VectorField& f);
// Reads pair `pair` of a PIV file; throws Error naming the file and what is missing.
VectorField read_field(const std::string& path, std::int64_t pair = 0);
// Number of pairs (first dimension of /piv/u).
std::int64_t field_pairs(const std::string& path);
// CSV: header line, then x_px,y_px,u_px,v_px,flag per vector.
void write_csv(const std::string& path, const VectorField& f, const std::string& header_comment);

}  // namespace shakelab::piv
