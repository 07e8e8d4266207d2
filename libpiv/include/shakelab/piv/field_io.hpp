#pragma once
// The PIV file (docs/formats.md, section PIV): the streaming writer of a run over
// many pairs (PivFileWriter, with the mean field and unit conversions), single-field
// files, and the readers. Every dataset written here is described in formats.md.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "shakelab/piv/analysis.hpp"
#include "shakelab/piv/field.hpp"
#include "shakelab/vision/hdf5_io.hpp"

namespace shakelab::piv {

// Writes /piv/x, /piv/y [ny, nx]; the caller appends /piv/u, /piv/v ... per pair.
void write_grid(vision::H5Writer& h5, const VectorField& f);
// A whole single-field file (used for truth files and single pairs):
// /piv/x, /piv/y [ny, nx], /piv/u, /piv/v, /piv/flag, /piv/peak_ratio [1, ny, nx].
// `attrs` go on /piv (e.g. a truth file's flow parameters).
void write_field(vision::H5Writer& h5, const VectorField& f, const vision::Attrs& attrs = {});
// Reads pair `pair` of a PIV file; throws Error naming the file and what is missing.
VectorField read_field(const std::string& path, std::int64_t pair = 0);
// Number of pairs (first dimension of /piv/u).
std::int64_t field_pairs(const std::string& path);
// Time average of fields over pairs: the mean of valid and replaced vectors, flagged
// invalid where no pair had one, masked where the last pair was masked.
class FieldMean {
 public:
  void add(const VectorField& f);
  std::int64_t pairs() const { return pairs_; }
  // Pairs that contributed at each vector.
  const std::vector<std::int64_t>& count() const { return count_; }
  const VectorField& last() const { return last_; }
  // The mean on the grid of the fields added (precondition: pairs() > 0).
  VectorField mean() const;

 private:
  VectorField last_;
  std::vector<double> sum_u_, sum_v_;
  std::vector<std::int64_t> count_;
  std::int64_t pairs_ = 0;
};

// Scales from px/frame to physical velocities. A scale is written only when known.
struct PivUnits {
  double fps = 0;                   // recording rate, frames/s (0: unknown)
  double m_per_px = 0;              // 0: not calibrated
  double particle_diameter_px = 0;  // d, for d/tau (with shake_hz)
  double shake_hz = 0;              // f = 1/tau
  bool metric() const { return m_per_px > 0 && fps > 0; }
  bool d_per_tau() const { return particle_diameter_px > 0 && shake_hz > 0 && fps > 0; }
};

// Extra per-pair datasets (/piv/<name>).
enum class DerivedQuantity { kVorticity, kDivergence, kSpeed };
const char* to_string(DerivedQuantity q);

// Streams the fields of many pairs into /piv/... of an open file: per pair u, v,
// flag, peak_ratio, the calibrated velocities and derived quantities; at finish()
// the mean field, frame numbers and times. Fields must be in px per recording frame
// (divide a pair's displacement by frame_b - frame_a first).
// Thread-safety: one writer, one thread.
class PivFileWriter {
 public:
  PivFileWriter(vision::H5Writer& h5, const PivUnits& units, std::vector<DerivedQuantity> derived = {});
  ~PivFileWriter();
  // The first field fixes the grid (written as /piv/x, /piv/y).
  void append(const VectorField& f, std::int64_t frame_a, std::int64_t frame_b);
  std::size_t pairs() const { return frame_a_.size(); }
  const FieldMean& mean() const { return mean_; }
  // Attributes of /piv (piv_attributes(), run statistics); may be called repeatedly.
  void set_attributes(const vision::Attrs& attrs);
  // Closes the streamed datasets (their last partial chunks written), then writes the
  // mean field and time_s. Precondition: pairs() > 0.
  void finish();

 private:
  void close_appenders();
  struct Appenders;
  vision::H5Writer& h5_;
  PivUnits units_;
  std::vector<DerivedQuantity> derived_;
  std::unique_ptr<Appenders> app_;
  FieldMean mean_;
  std::vector<std::int64_t> frame_a_, frame_b_;
};

// How a run was made, for the /piv attributes.
struct PivRunInfo {
  std::string mask = "none";  // mask image file, or "none"
  std::int64_t pair_gap = 1;
  bool ensemble = false;
};
// The /piv attributes that record every option, the mode and the scales.
vision::Attrs piv_attributes(const PivOptions& options, const PivRunInfo& run, const PivUnits& units);

// The mean field of a PIV file written by PivFileWriter (/piv/mean_u, mean_v,
// mean_count on the /piv/x, /piv/y grid); flags: valid where mean_count > 0, else
// invalid. Throws Error naming the file and what is missing.
VectorField read_mean_field(const std::string& path);

// CSV: header line, then x_px,y_px,u_px,v_px,flag per vector.
void write_csv(const std::string& path, const VectorField& f, const std::string& header_comment);

}  // namespace shakelab::piv
