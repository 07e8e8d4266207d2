#include "shakelab/vision/profile_io.hpp"

#include <fstream>

#include "shakelab/vision/error.hpp"
#include "shakelab/vision/output_file.hpp"

namespace shakelab::vision {

namespace {
const std::string kFraction = "fraction of full scale (0..1)";
}

ProfileWriter::ProfileWriter(H5Writer& h5, int width, double particle_diameter_px)
    : h5_(h5),
      width_(width),
      d_px_(particle_diameter_px),
      intensity_(h5, "/profile/intensity", {static_cast<hsize_t>(width)},
                 {{"units", kFraction}, {"axes", std::string("frame, column x (px, right)")}}),
      stats_(width) {}

void ProfileWriter::append(const float* profile, std::int64_t frame_index, double time_s) {
  intensity_.append(profile);
  h5_.flush_if_due();
  stats_.add(profile);
  frame_index_.push_back(frame_index);
  time_s_.push_back(time_s);
}

std::vector<float> ProfileWriter::x_px() const {
  std::vector<float> x(static_cast<std::size_t>(width_));
  for (int i = 0; i < width_; ++i) x[static_cast<std::size_t>(i)] = static_cast<float>(i) + 0.5f;
  return x;
}

void ProfileWriter::finish(const Attrs& attrs) {
  intensity_.close();  // the last partial chunk, before the summaries
  const auto x = x_px();
  h5_.write("/profile/mean", stats_.mean(), {{"units", kFraction}});
  h5_.write("/profile/std", stats_.std_dev(),
            {{"units", kFraction}, {"definition", std::string("population standard deviation over frames")}});
  h5_.write("/profile/x_px", x, {{"units", std::string("px")}, {"definition", std::string("column centre, x right")}});
  if (d_px_ > 0) {
    std::vector<float> x_d(x);
    for (auto& v : x_d) v = static_cast<float>(v / d_px_);
    h5_.write("/profile/x_d", x_d, {{"units", std::string("particle diameters")}});
  }
  h5_.write("/profile/frame_index", frame_index_, {{"units", std::string("frame number in source")}});
  h5_.write("/profile/time_s", time_s_,
            {{"units", std::string("s")}, {"definition", std::string("frame_index / fps (0 if fps unknown)")}});
  if (!base_rows_.empty())
    h5_.write("/profile/base_row_px", base_rows_,
              {{"units", std::string("px")},
               {"definition", std::string("base plate row detected in each frame (docs/base.md); the strip is placed "
                                          "strip_center_d above it")}});
  h5_.set_attrs("/profile", attrs);
}

ProfileFile read_profile(const std::string& path) {
  H5Reader r(path);
  if (!r.exists("/profile/mean")) throw Error("'" + path + "' is not a shakelab profile file (no /profile/mean)");
  ProfileFile p;
  p.binarized = r.has_attr("/profile", "input") && r.attr_string("/profile", "input") == "binarized frames";
  p.particle_diameter_px =
      r.has_attr("/profile", "particle_diameter_px") ? r.attr_double("/profile", "particle_diameter_px") : 0.0;
  if (!(p.particle_diameter_px > 0)) p.particle_diameter_px = 0;
  p.x_px = r.read<float>("/profile/x_px");
  p.mean = r.read<float>("/profile/mean");
  p.std = r.read<float>("/profile/std");
  if (p.x_px.size() != p.mean.size() || p.std.size() != p.mean.size())
    throw Error("'" + path + "': /profile/x_px, mean and std differ in length");
  return p;
}

void write_profile_csv(const std::string& path, const std::vector<float>& x_px, double diameter_px,
                       const std::vector<float>& mean, const std::vector<float>& sd, const std::string& comment) {
  OutputFile out(path);
  {
    std::ofstream f(out.temp_path());
    if (!f) throw Error("cannot create '" + path + "'");
    f << "# shakelab " << shakelab_version() << " strip-averaged intensity profile\n";
    f << "# " << comment << "\n";
    f << (diameter_px > 0 ? "x_px,x_d,mean,std\n" : "x_px,mean,std\n");
    for (std::size_t i = 0; i < mean.size(); ++i) {
      f << x_px[i] << ',';
      if (diameter_px > 0) f << x_px[i] / diameter_px << ',';
      f << mean[i] << ',' << sd[i] << '\n';
    }
    if (!f) throw Error("cannot write '" + path + "'");
  }
  out.commit();
}

}  // namespace shakelab::vision
