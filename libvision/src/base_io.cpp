#include "shakelab/vision/base_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "shakelab/vision/error.hpp"

namespace shakelab::vision {

double BaseSeries::max_true_error_px() const {
  double worst = 0;
  for (std::size_t i = 0; i < row_px.size() && i < true_row_px.size(); ++i)
    if (std::isfinite(row_px[i]) && std::isfinite(true_row_px[i]))
      worst = std::max(worst, std::abs(row_px[i] - true_row_px[i]));
  return worst;
}

void BaseSeriesBuilder::add(const Frame& f, double true_row_px) {
  scaled_.resize(f.width(), f.height());
  const float scale = static_cast<float>(1.0 / f.max_level());
  for (int y = 0; y < f.height(); ++y) {
    const auto* in = f.pixels.row(y);
    float* out = scaled_.row(y);
    for (int x = 0; x < f.width(); ++x) out[x] = static_cast<float>(in[x]) * scale;
  }
  if (s_.frame_index.empty()) s_.walls = detect_walls(scaled_.view());
  double previous = std::numeric_limits<double>::quiet_NaN();
  for (auto it = s_.row_px.rbegin(); it != s_.row_px.rend(); ++it)
    if (std::isfinite(*it)) {
      previous = *it;
      break;
    }
  const BaseRow b = detect_base(scaled_.view(), s_.walls, options_, previous);
  s_.frame_index.push_back(f.index);
  s_.time_s.push_back(f.time_s);
  s_.row_px.push_back(b.found ? b.row_px : std::numeric_limits<double>::quiet_NaN());
  s_.columns_used.push_back(b.columns_used);
  if (std::isfinite(true_row_px)) s_.true_row_px.push_back(true_row_px);
  if (b.found) {
    ++s_.found;
  } else if (s_.first_failure < 0) {
    s_.first_failure = f.index;
    s_.first_failure_reason = b.reason;
  }
}

const BaseSeries& BaseSeriesBuilder::finish(const std::string& input_name) {
  const std::int64_t n = s_.frames();
  if (n == 0) throw Error("'" + input_name + "': the frame range selects no frames");
  if (2 * s_.found < n)
    throw Error("'" + input_name + "': no base found in " + std::to_string(n - s_.found) + " of " + std::to_string(n) +
                " frames; first, frame " + std::to_string(s_.first_failure) + ": " + s_.first_failure_reason);
  return s_;
}

BaseDrive measure_drive(const BaseSeries& s, double fps, double px_per_m) {
  BaseDrive d;
  if (!(fps > 0)) {
    d.no_fit_reason = "the input stores no frame rate (give --fps)";
    return d;
  }
  d.fit = fit_sine(s.time_s, s.row_px, 0.0);
  if (!d.fit.ok) {
    d.no_fit_reason = d.fit.reason;
    return d;
  }
  if (px_per_m > 0) {
    d.px_per_m = px_per_m;
    d.amplitude_m = d.fit.amplitude_px / px_per_m;
    d.gamma = drive_gamma(d.amplitude_m, d.fit.frequency_hz);
  }
  return d;
}

DriveEstimate drive_from_base(const BaseSeries& s, double fps) {
  DriveEstimate e;
  const BaseDrive d = measure_drive(s, fps, 0.0);
  char buf[200];
  if (!d.fit.ok) {
    e.note = "the base plate gave no drive: " + d.no_fit_reason;
    return e;
  }
  std::snprintf(buf, sizeof buf, "base plate sine fit over %lld of %lld frames: amplitude %.3g px, residual %.3g px",
                static_cast<long long>(s.found), static_cast<long long>(s.frames()), d.fit.amplitude_px,
                d.fit.residual_px);
  e.note = buf;
  if (!(d.fit.amplitude_px >= kMinDriveAmplitudePx) ||
      !(d.fit.residual_px <= kMaxDriveResidualFraction * d.fit.amplitude_px)) {
    e.note += " (not a drive: needs >= 1 px and residual <= 1/4 of it)";
    return e;
  }
  e.found = true;
  e.shake_hz = d.fit.frequency_hz;
  return e;
}

void write_base(H5Writer& h5, const BaseSeries& s, const BaseDrive& d, const std::string& source_file, double fps) {
  const auto cr = [](const char* t) { return std::string(t); };
  h5.write("/base/row_px", s.row_px,
           {{"units", cr("px")},
            {"definition", cr("continuous image row of the base plate's top surface; rows grow downward, pixel row i "
                              "covers [i, i+1); NaN where no base was found")}});
  h5.write("/base/time_s", s.time_s,
           {{"units", cr("s")}, {"definition", cr("frame time (frame_index / fps; 0 if unknown)")}});
  h5.write("/base/frame_index", s.frame_index, {{"units", cr("frame number in source")}});
  h5.write("/base/columns_used", s.columns_used,
           {{"units", cr("columns")}, {"definition", cr("columns with a clean plate edge")}});
  if (!s.true_row_px.empty())
    h5.write("/base/true_row_px", s.true_row_px,
             {{"units", cr("px")}, {"definition", cr("row of the simulation's recorded box position (renderer camera)")}});
  Attrs attrs{{"source_file", source_file},
              {"fps", fps},
              {"frames", s.frames()},
              {"frames_found", s.found},
              {"wall_left_px", std::int64_t{s.walls.left_found ? s.walls.left_px : -1}},
              {"wall_right_px", std::int64_t{s.walls.right_found ? s.walls.right_px : -1}},
              {"walls_note", cr("first column inside the cell / one past the last; -1 = no wall found")}};
  if (!s.true_row_px.empty()) attrs.push_back({"max_row_error_px", s.max_true_error_px()});
  if (!d.fit.ok) {
    attrs.push_back({"fit", "none: " + d.no_fit_reason});
  } else {
    attrs.push_back({"fit", cr("row_px = offset_px + amplitude_px sin(2 pi frequency_hz time_s + phase_rad)")});
    attrs.push_back({"amplitude_px", d.fit.amplitude_px});
    attrs.push_back({"frequency_hz", d.fit.frequency_hz});
    attrs.push_back({"phase_rad", d.fit.phase_rad});
    attrs.push_back({"offset_px", d.fit.offset_px});
    attrs.push_back({"residual_px", d.fit.residual_px});
    if (d.px_per_m > 0) {
      attrs.push_back({"px_per_m", d.px_per_m});
      attrs.push_back({"amplitude_m", d.amplitude_m});
      attrs.push_back({"gamma", d.gamma});
      attrs.push_back({"gamma_definition", cr("4 pi^2 amplitude_m frequency_hz^2 / 9.81 m/s^2")});
    }
  }
  h5.set_attrs("/base", attrs);
}

std::string summarize(const BaseSeries& s, const BaseDrive& d) {
  std::string line = "base: " + std::to_string(s.found) + " of " + std::to_string(s.frames()) + " frames";
  char buf[512];
  if (!s.true_row_px.empty()) {
    std::snprintf(buf, sizeof buf, ", max |row - true row| %.3f px", s.max_true_error_px());
    line += buf;
  }
  if (!d.fit.ok) return line + "; no fit: " + d.no_fit_reason;
  std::snprintf(buf, sizeof buf, ": A = %.4g px, f = %.6g Hz, phase = %.4f rad, offset = %.2f px, residual = %.3g px",
                d.fit.amplitude_px, d.fit.frequency_hz, d.fit.phase_rad, d.fit.offset_px, d.fit.residual_px);
  line += buf;
  if (d.px_per_m > 0) {
    std::snprintf(buf, sizeof buf, ", A = %.4g mm, Gamma = %.4g", 1e3 * d.amplitude_m, d.gamma);
    line += buf;
  }
  return line;
}

}  // namespace shakelab::vision
