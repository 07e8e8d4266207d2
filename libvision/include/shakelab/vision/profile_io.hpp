#pragma once
// The profile file (docs/formats.md, "Profiles"): a streaming writer of I(x, t) with
// its time statistics, the reader, and the mean-profile CSV. Every dataset written
// here is described in formats.md.
#include <cstdint>
#include <string>
#include <vector>

#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/profile.hpp"

namespace shakelab::vision {

// Streams strip profiles into /profile/intensity of an open file, keeping the time
// statistics; finish() writes the mean, s.d., coordinates and frame numbers.
// Thread-safety: one writer, one thread.
class ProfileWriter {
 public:
  // width: columns per profile. particle_diameter_px > 0 adds x in diameters.
  ProfileWriter(H5Writer& h5, int width, double particle_diameter_px = 0);
  // One frame's profile (width values, fraction of full scale).
  void append(const float* profile, std::int64_t frame_index, double time_s);
  std::int64_t frames() const { return stats_.count(); }
  const ProfileStatistics& statistics() const { return stats_; }
  const std::vector<std::int64_t>& frame_index() const { return frame_index_; }
  const std::vector<double>& time_s() const { return time_s_; }
  // Column centres x + 0.5, px.
  std::vector<float> x_px() const;
  // The strip followed the base (profile --follow-base): the base row of each
  // frame, written by finish() as /profile/base_row_px.
  void set_base_rows(std::vector<double> rows) { base_rows_ = std::move(rows); }
  // mean, std, x_px (x_d), frame_index, time_s, base_row_px (when set), and `attrs`
  // on /profile.
  void finish(const Attrs& attrs);

 private:
  H5Writer& h5_;
  int width_;
  double d_px_;
  H5Appender<float> intensity_;
  ProfileStatistics stats_;
  std::vector<std::int64_t> frame_index_;
  std::vector<double> time_s_;
  std::vector<double> base_rows_;
};

// What a profile file holds (the time series is not read).
struct ProfileFile {
  std::vector<float> x_px, mean, std;
  double particle_diameter_px = 0;  // 0 when not given
  bool binarized = false;           // attribute input = "binarized frames"
};
// Throws Error naming the file when it is not a profile file.
ProfileFile read_profile(const std::string& path);

// CSV of the mean profile: two comment lines ("# shakelab VERSION <what>" and
// "# <comment>"), a header x_px[,x_d],mean,std, one row per column. Written through a
// .partial name.
void write_profile_csv(const std::string& path, const std::vector<float>& x_px, double particle_diameter_px,
                       const std::vector<float>& mean, const std::vector<float>& sd, const std::string& comment);

}  // namespace shakelab::vision
