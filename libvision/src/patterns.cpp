#include "shakelab/vision/patterns.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <numbers>

#include "shakelab/vision/error.hpp"

namespace shakelab::vision {
namespace {

std::string num(double v, int digits = 3) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

void require(bool ok, const std::string& field, double value, const std::string& rule) {
  if (!ok) throw Error(field + " = " + num(value, 6) + ": " + rule);
}

// Margin of v over threshold t on the scale s, clipped to [0, 1].
double margin(double v, double t, double s) { return std::clamp((v - t) / s, 0.0, 1.0); }

// Mean of v[b .. b + win) (the profiles' 1 d windows), and the largest such mean over a
// profile of nb bins (0 when the profile is shorter than a window).
double window_mean(const double* v, int b, int win) {
  double s = 0;
  for (int k = 0; k < win; ++k) s += v[b + k];
  return s / win;
}
double densest_window(const double* v, int nb, int win) {
  double densest = 0;
  for (int b = 0; b + win <= nb; ++b) densest = std::max(densest, window_mean(v, b, win));
  return densest;
}

}  // namespace

const char* to_string(PatternLabel l) {
  switch (l) {
    case PatternLabel::kSolid: return "solid";
    case PatternLabel::kBouncing: return "BB";
    case PatternLabel::kWave: return "UW";
    case PatternLabel::kLeidenfrost: return "LS";
    case PatternLabel::kGas: return "gas";
    case PatternLabel::kCluster: return "cluster";
    case PatternLabel::kConvection: return "convection";
    default: return "undetermined";
  }
}

const char* describe(PatternLabel l) {
  switch (l) {
    case PatternLabel::kSolid: return "solid bed";
    case PatternLabel::kBouncing: return "bouncing bed";
    case PatternLabel::kWave: return "undulatory wave";
    case PatternLabel::kLeidenfrost: return "Leidenfrost state";
    case PatternLabel::kGas: return "gas";
    case PatternLabel::kCluster: return "cluster";
    case PatternLabel::kConvection: return "convection";
    default: return "undetermined";
  }
}

std::string pattern_codes() {
  std::string s;
  for (int i = 0; i <= 7; ++i)
    s += (i ? ", " : "") + std::to_string(i) + " " + to_string(static_cast<PatternLabel>(i));
  return s;
}

std::vector<std::pair<int, int>> column_edges(int width_px, int column_px) {
  // The rule of SymmetryAnalyzer (symmetry.hpp): a remainder narrower than half a
  // column joins the last column.
  int n = std::max(1, width_px / column_px);
  if (width_px - n * column_px >= (column_px + 1) / 2) ++n;
  std::vector<std::pair<int, int>> e;
  for (int c = 0; c < n; ++c) e.emplace_back(c * column_px, c + 1 == n ? width_px : (c + 1) * column_px);
  return e;
}

void ProfileAccumulatorOptions::validate() const {
  require(column_px >= 1, "--column-px", column_px, "must be at least 1");
  require(diameter_px > 0, "--particle-diameter-px", diameter_px, "must be > 0");
  require(bin_px >= 0, "bin_px", bin_px, "must be >= 0 (0 = half a diameter)");
  require(max_height_d >= 0, "max_height_d", max_height_d, "must be >= 0");
  require(layer_fraction > 0 && layer_fraction < 1, "--layer-fraction", layer_fraction, "must lie in (0, 1)");
  require(min_gap_d >= 0, "--min-gap-d", min_gap_d, "must be >= 0");
}

ColumnProfileAccumulator::ColumnProfileAccumulator(const ProfileAccumulatorOptions& options, int width, int height)
    : opt_(options), width_(width), height_(height) {
  opt_.validate();
  if (opt_.region.rows() <= 0) opt_.region = {0, height};
  check_strip(opt_.region, height, "--rows");
  if (opt_.column_px > width)
    throw Error("--column-px " + std::to_string(opt_.column_px) + ": wider than the " + std::to_string(width) +
                " px frame");
  if (!(opt_.bin_px > 0)) opt_.bin_px = 0.5 * opt_.diameter_px;
  const double top_px = opt_.max_height_d > 0 ? opt_.max_height_d * opt_.diameter_px : opt_.region.rows();
  acc_.edges = column_edges(width, opt_.column_px);
  acc_.columns = static_cast<int>(acc_.edges.size());
  acc_.bins = std::max(1, static_cast<int>(std::ceil(top_px / opt_.bin_px)));
  acc_.bin_px = opt_.bin_px;
  const std::size_t nc = static_cast<std::size_t>(acc_.columns), nb = static_cast<std::size_t>(acc_.bins);
  acc_.fraction.assign(nc * nb, 0.0);
  if (opt_.line_density) line_sum_.assign(nc * nb, 0.0);
  if (phase_resolved()) {
    phase_cover_sum_.assign(static_cast<std::size_t>(kProfilePhaseBins) * nc * nb, 0.0);
    phase_weight_.assign(static_cast<std::size_t>(kProfilePhaseBins) * nb, 0.0);
  }
  frame_profile_.assign(nc * nb, 0.0);
  // Per-bin counts of frames in which the bin was inside the analysed rows (the
  // profile's top bins leave the frame when the base is low).
  weight_frames_.assign(nb, 0.0);
  com_sum_.assign(nc, 0.0);
  com_sq_.assign(nc, 0.0);
  com_frames_.assign(nc, 0.0);
  floating_.assign(nc, 0);
  dense_.assign(nc, 0);
}

int ColumnProfileAccumulator::window_bins() const {
  return std::max(1, static_cast<int>(std::lround(opt_.diameter_px / acc_.bin_px)));
}

void ColumnProfileAccumulator::add(ImageView<std::uint8_t> binary, double base_row_px) {
  accumulate(binary.width(), binary.height(), [&](int y, int x0, int x1) {
    const std::uint8_t* row = binary.row(y);
    int n = 0;
    for (int x = x0; x < x1; ++x) n += row[x] != 0;
    return n;
  }, base_row_px);
}

void ColumnProfileAccumulator::add(ImageView<std::uint16_t> frame, double lo, double hi, double base_row_px) {
  accumulate(frame.width(), frame.height(), [&](int y, int x0, int x1) {
    const std::uint16_t* row = frame.row(y);
    int n = 0;
    for (int x = x0; x < x1; ++x) n += (row[x] < lo) | (row[x] > hi);
    return n;
  }, base_row_px);
}

template <class Count>
void ColumnProfileAccumulator::accumulate(int width, int height, const Count& count, double base_row_px) {
  if (width != width_ || height != height_)
    throw Error("ColumnProfileAccumulator: frame " + std::to_string(width) + "x" + std::to_string(height) +
                ", expected " + std::to_string(width_) + "x" + std::to_string(height_));
  const std::int64_t frame_index = acc_.frames++;
  // The base is in view when its top surface lies inside the analysed rows.
  if (!std::isfinite(base_row_px) || base_row_px <= opt_.region.row_begin || base_row_px > opt_.region.row_end)
    return;
  ++acc_.frames_with_base;
  const int nc = acc_.columns, nb = acc_.bins;
  std::fill(frame_profile_.begin(), frame_profile_.end(), 0.0);
  std::vector<double> rows_in_bin(static_cast<std::size_t>(nb), 0.0);
  std::vector<double> com_z(static_cast<std::size_t>(nc), 0.0), com_n(static_cast<std::size_t>(nc), 0.0);
  const int y_end = std::min(opt_.region.row_end, static_cast<int>(std::ceil(base_row_px)));
  for (int y = opt_.region.row_begin; y < y_end; ++y) {
    const double z = base_row_px - (y + 0.5);  // row centre above the base
    if (z < 0) continue;
    const int b = static_cast<int>(z / acc_.bin_px);
    if (b >= nb) continue;
    rows_in_bin[static_cast<std::size_t>(b)] += 1;
    for (int c = 0; c < nc; ++c) {
      const int n = count(y, acc_.edges[c].first, acc_.edges[c].second);
      frame_profile_[static_cast<std::size_t>(c) * nb + b] += n;
      com_z[c] += n * z;
      com_n[c] += n;
    }
  }
  for (int b = 0; b < nb; ++b)
    if (rows_in_bin[b] > 0) weight_frames_[b] += 1;
  // This frame's phase bin over two drive periods (the phase of frame 0 is arbitrary:
  // only the bins' separation matters).
  int phase = 0;
  if (phase_resolved()) {
    const double cycles = std::fmod(static_cast<double>(frame_index) / opt_.frames_per_period, 2.0);
    phase = std::min(kProfilePhaseBins - 1, static_cast<int>(cycles / 2.0 * kProfilePhaseBins));
    for (int b = 0; b < nb; ++b)
      if (rows_in_bin[b] > 0) phase_weight_[static_cast<std::size_t>(phase) * nb + b] += 1;
  }
  // The dense layer of this frame: there is one where the solid fraction averaged
  // over one diameter of height reaches layer_fraction; its bottom is the lowest such
  // window, or with line_density the lowest window whose line density reaches
  // kLayerEdgeFraction of the densest window's.
  const int win = window_bins();
  const int gap_bins = static_cast<int>(std::ceil(opt_.min_gap_d * opt_.diameter_px / acc_.bin_px - 1e-9));
  std::vector<double> line(opt_.line_density ? static_cast<std::size_t>(nb) : 0, 0.0);
  for (int c = 0; c < nc; ++c) {
    const double w = acc_.edges[c].second - acc_.edges[c].first;
    double* p = &frame_profile_[static_cast<std::size_t>(c) * nb];
    for (int b = 0; b < nb; ++b) p[b] = rows_in_bin[b] > 0 ? p[b] / (w * rows_in_bin[b]) : 0.0;
    for (int b = 0; b < nb; ++b)
      if (rows_in_bin[b] > 0) acc_.fraction[static_cast<std::size_t>(c) * nb + b] += p[b];
    if (phase_resolved())
      for (int b = 0; b < nb; ++b)
        if (rows_in_bin[b] > 0) phase_cover_sum_[(static_cast<std::size_t>(phase) * nc + c) * nb + b] += p[b];
    int bottom = -1;
    for (int b = 0; b + win <= nb && bottom < 0; ++b)
      if (window_mean(p, b, win) >= opt_.layer_fraction) bottom = b;
    if (opt_.line_density) {
      // -ln(1 - c) per bin: grain cross-sections along the line of sight for grains
      // overlapping at random through the depth; a fully covered bin says only "at
      // least ln(2 W)" for its W pixels (c capped half a pixel below full, the rule of
      // the symmetry's bed weight).
      for (int b = 0; b < nb; ++b) {
        const double px = w * rows_in_bin[b];
        line[b] = px > 0 ? -std::log1p(-std::min(p[b], 1.0 - 0.5 / px)) : 0.0;
        if (px > 0) line_sum_[static_cast<std::size_t>(c) * nb + b] += line[b];
      }
      if (bottom >= 0) {
        const double densest = densest_window(line.data(), nb, win);
        bottom = -1;
        for (int b = 0; b + win <= nb && bottom < 0; ++b)
          if (window_mean(line.data(), b, win) >= kLayerEdgeFraction * densest) bottom = b;
      }
    }
    if (bottom >= 0) {
      ++dense_[c];
      if (bottom >= gap_bins) ++floating_[c];
    }
    if (com_n[c] > 0) {
      const double h = com_z[c] / com_n[c];
      com_sum_[c] += h;
      com_sq_[c] += h * h;
      com_frames_[c] += 1;
    }
  }
}

ColumnProfiles ColumnProfileAccumulator::result() const {
  ColumnProfiles r = acc_;
  const std::size_t nc = static_cast<std::size_t>(r.columns), nb = static_cast<std::size_t>(r.bins);
  for (std::size_t c = 0; c < nc; ++c)
    for (std::size_t b = 0; b < nb; ++b)
      r.fraction[c * nb + b] = weight_frames_[b] > 0 ? acc_.fraction[c * nb + b] / weight_frames_[b] : 0.0;
  if (opt_.line_density) {
    r.line_density.assign(nc * nb, 0.0);
    for (std::size_t c = 0; c < nc; ++c)
      for (std::size_t b = 0; b < nb; ++b)
        r.line_density[c * nb + b] = weight_frames_[b] > 0 ? line_sum_[c * nb + b] / weight_frames_[b] : 0.0;
  }
  if (phase_resolved()) {
    const int win = window_bins();
    // Coverage is averaged within each phase bin before it is turned into a line
    // density: -ln(1 - c) of a single frame's small bin is biased up where c
    // fluctuates (Jensen; ~+30 % for a 2 d x 0.5 d bin), that of the mean coverage
    // of a stationary Boolean model is not.
    r.phase_peak_line_density.assign(nc, 0.0);
    std::vector<double> mean(nb);
    for (std::size_t c = 0; c < nc; ++c) {
      const double full = 1.0 - 0.5 / ((r.edges[c].second - r.edges[c].first) * r.bin_px);  // half a pixel
      double sum = 0;
      int phases = 0;
      for (std::size_t k = 0; k < static_cast<std::size_t>(kProfilePhaseBins); ++k) {
        bool any = false;
        for (std::size_t b = 0; b < nb; ++b) {
          const double w = phase_weight_[k * nb + b];
          mean[b] = w > 0 ? -std::log1p(-std::min(full, phase_cover_sum_[(k * nc + c) * nb + b] / w)) : 0.0;
          any = any || w > 0;
        }
        if (!any) continue;
        sum += densest_window(mean.data(), r.bins, win);
        ++phases;
      }
      r.phase_peak_line_density[c] = phases > 0 ? sum / phases : 0.0;
    }
  }
  r.floating.assign(nc, 0.0);
  r.dense_frames.assign(nc, 0.0);
  r.com_mean_px.assign(nc, 0.0);
  r.com_sd_px.assign(nc, 0.0);
  const double fb = static_cast<double>(std::max<std::int64_t>(1, r.frames_with_base));
  for (std::size_t c = 0; c < nc; ++c) {
    r.floating[c] = floating_[c] / fb;
    r.dense_frames[c] = dense_[c] / fb;
    const double n = com_frames_[c];
    if (n > 0) {
      const double m = com_sum_[c] / n;
      r.com_mean_px[c] = m;
      r.com_sd_px[c] = std::sqrt(std::max(0.0, com_sq_[c] / n - m * m));
    }
  }
  return r;
}

void PatternOptions::validate() const {
  require(diameter_px > 0, "--particle-diameter-px", diameter_px, "must be > 0");
  require(min_periods > 0, "--min-periods", min_periods, "must be > 0");
  require(min_frames_per_period > 0, "--min-frames-per-period", min_frames_per_period, "must be > 0");
  require(min_base_fraction > 0 && min_base_fraction <= 1, "--min-base-fraction", min_base_fraction,
          "must lie in (0, 1]");
  require(dense_fraction > 0 && dense_fraction < 1, "--dense-fraction", dense_fraction, "must lie in (0, 1)");
  require(inversion_depth > 0 && inversion_depth < 1, "--inversion-depth", inversion_depth, "must lie in (0, 1)");
  require(floating_fraction > 0 && floating_fraction <= 1, "--floating-fraction", floating_fraction,
          "must lie in (0, 1]");
  require(solid_motion_d > 0, "--solid-motion-d", solid_motion_d, "must be > 0");
  require(min_flow_d_per_period >= 0, "--min-flow", min_flow_d_per_period, "must be >= 0");
  require(max_divergence_ratio > 0, "--max-divergence-ratio", max_divergence_ratio, "must be > 0");
  require(roll_fraction > 0 && roll_fraction < 1, "--roll-fraction", roll_fraction, "must lie in (0, 1)");
  require(min_segment_columns >= 1, "--min-segment-columns", min_segment_columns, "must be at least 1");
}

RollResult find_rolls(const MeanFlow& f, const PatternOptions& o, double shake_hz) {
  RollResult r;
  r.given = !f.empty();
  if (!r.given) return r;
  const int nx = f.nx(), nz = f.nz();
  const std::size_t n = static_cast<std::size_t>(nx) * nz;
  if (f.vx.size() != n || f.vz.size() != n || f.valid.size() != n)
    throw Error("mean flow: vx, vz, valid must hold nx x nz = " + std::to_string(n) + " values");
  if (nx < 3 || nz < 2) {
    r.reason = "the velocity field has " + std::to_string(nx) + " x " + std::to_string(nz) +
               " cells: at least 3 x 2 are needed to count rolls";
    return r;
  }
  if (!(shake_hz > 0)) {
    r.reason = "the drive frequency is unknown: the roll-speed threshold is in diameters per period";
    return r;
  }
  auto ok = [&](int ix, int iz) { return f.valid[static_cast<std::size_t>(iz) * nx + ix] != 0; };
  auto at = [&](const std::vector<float>& v, int ix, int iz) { return v[static_cast<std::size_t>(iz) * nx + ix]; };
  // d/dx and d/dz by central differences (one-sided at edges or next to an
  // invalid cell); NaN where neither neighbour is valid.
  auto ddx = [&](const std::vector<float>& v, int ix, int iz) {
    const int a = ix > 0 && ok(ix - 1, iz) ? ix - 1 : ix, b = ix + 1 < nx && ok(ix + 1, iz) ? ix + 1 : ix;
    return a == b ? std::nan("") : (at(v, b, iz) - at(v, a, iz)) / (f.x_px[b] - f.x_px[a]);
  };
  auto ddz = [&](const std::vector<float>& v, int ix, int iz) {
    const int a = iz > 0 && ok(ix, iz - 1) ? iz - 1 : iz, b = iz + 1 < nz && ok(ix, iz + 1) ? iz + 1 : iz;
    return a == b ? std::nan("") : (at(v, ix, b) - at(v, ix, a)) / (f.z_px[b] - f.z_px[a]);
  };
  std::vector<double> w(n, std::nan("")), dv(n, std::nan(""));
  double s2 = 0;
  int nv = 0, nd = 0;
  for (int iz = 0; iz < nz; ++iz)
    for (int ix = 0; ix < nx; ++ix) {
      if (!ok(ix, iz)) continue;
      s2 += double(at(f.vx, ix, iz)) * at(f.vx, ix, iz) + double(at(f.vz, ix, iz)) * at(f.vz, ix, iz);
      ++nv;
      const double dvz_dx = ddx(f.vz, ix, iz), dvx_dz = ddz(f.vx, ix, iz);
      const double dvx_dx = ddx(f.vx, ix, iz), dvz_dz = ddz(f.vz, ix, iz);
      if (std::isnan(dvz_dx) || std::isnan(dvx_dz) || std::isnan(dvx_dx) || std::isnan(dvz_dz)) continue;
      // z up, x right: > 0 counter-clockwise.
      w[static_cast<std::size_t>(iz) * nx + ix] = dvz_dx - dvx_dz;
      dv[static_cast<std::size_t>(iz) * nx + ix] = dvx_dx + dvz_dz;
      ++nd;
    }
  if (nd < 3) {
    r.reason = "fewer than 3 cells of the velocity field have valid neighbours for derivatives";
    return r;
  }
  r.rms_speed_px_s = std::sqrt(s2 / nv);
  for (int ix = 0; ix < nx; ++ix) {
    double sum = 0;
    int k = 0;
    for (int iz = 0; iz < nz; ++iz)
      if (ok(ix, iz)) {
        sum += double(at(f.vx, ix, iz)) * at(f.vx, ix, iz) + double(at(f.vz, ix, iz)) * at(f.vz, ix, iz);
        ++k;
      }
    r.column_x_px.push_back(f.x_px[ix]);
    r.column_speed_px_s.push_back(k ? std::sqrt(sum / k) : 0.0);
  }
  // Column means over height: Omega(x) has one sign across each roll; D(x), the
  // column-mean divergence, is what noise leaves (a steady mean flow of rolls is
  // nearly divergence-free), so its rms is the noise level of Omega.
  std::vector<double> om(static_cast<std::size_t>(nx), 0.0), zc(static_cast<std::size_t>(nx), 0.0);
  double peak = 0, o2 = 0, d2 = 0;
  for (int ix = 0; ix < nx; ++ix) {
    double s = 0, sd = 0, best = -1;
    int k = 0;
    for (int iz = 0; iz < nz; ++iz) {
      const double v = w[static_cast<std::size_t>(iz) * nx + ix];
      if (std::isnan(v)) continue;
      s += v;
      sd += dv[static_cast<std::size_t>(iz) * nx + ix];
      ++k;
      if (std::fabs(v) > best) best = std::fabs(v), zc[ix] = f.z_px[iz];
    }
    om[ix] = k ? s / k : 0.0;
    const double dm = k ? sd / k : 0.0;
    o2 += om[ix] * om[ix];
    d2 += dm * dm;
    peak = std::max(peak, std::fabs(om[ix]));
  }
  r.divergence_ratio = o2 > 0 ? std::sqrt(d2 / o2) : INFINITY;
  const double min_speed = o.min_flow_d_per_period * o.diameter_px * shake_hz;
  if (r.rms_speed_px_s < min_speed) {
    r.determined = true;  // no mean flow to speak of: no rolls
    r.reason = "no mean flow: rms speed " + num(r.rms_speed_px_s / (o.diameter_px * shake_hz)) +
               " d per period, below " + num(o.min_flow_d_per_period);
    return r;
  }
  if (r.divergence_ratio > o.max_divergence_ratio) {
    r.reason = "velocity field too noisy to count rolls: the rms column-mean divergence is " + num(r.divergence_ratio) +
               " x the rms column-mean vorticity (criterion: at most " + num(o.max_divergence_ratio) +
               "; rolls of a steady mean flow are nearly divergence-free, measurement noise is not)";
    return r;
  }
  // A roll's extremum must stand out of the largest one and of the noise (3 x rms D).
  const double thr = std::max(o.roll_fraction * peak, 3 * std::sqrt(d2 / nx));
  r.significant_hz = thr;
  struct Run {
    int a, b, sign;
    double ext;
  };
  // Runs of one sign of Omega (a zero continues the run it is in).
  std::vector<Run> runs;
  for (int ix = 0; ix < nx; ++ix) {
    int s = om[ix] > 0 ? 1 : (om[ix] < 0 ? -1 : 0);
    if (s == 0) s = runs.empty() ? 1 : runs.back().sign;
    if (runs.empty() || runs.back().sign != s)
      runs.push_back({ix, ix, s, std::fabs(om[ix])});
    else
      runs.back().b = ix, runs.back().ext = std::max(runs.back().ext, std::fabs(om[ix]));
  }
  // A run whose extremum is below thr is not a roll; two rolls of one sign with
  // only such a run between them are one roll.
  std::vector<Run> sig;
  for (const auto& run : runs) {
    if (run.ext < thr) continue;
    if (!sig.empty() && sig.back().sign == run.sign)
      sig.back().b = run.b, sig.back().ext = std::max(sig.back().ext, run.ext);
    else
      sig.push_back(run);
  }
  const double dx = nx > 1 ? (f.x_px.back() - f.x_px.front()) / (nx - 1) : 1.0;
  const double dz = nz > 1 ? (f.z_px.back() - f.z_px.front()) / (nz - 1) : 1.0;
  for (std::size_t i = 0; i < sig.size(); ++i) {
    const Run& s = sig[i];
    Roll roll;
    int best = s.a;
    for (int ix = s.a; ix <= s.b; ++ix)
      if (std::fabs(om[ix]) > std::fabs(om[best])) best = ix;
    roll.x_px = f.x_px[best];
    roll.z_px = zc[best];
    roll.vorticity_hz = om[best];
    // Extent: halfway into the gap to the neighbouring roll (its zero crossing when
    // adjacent), the grid's edge at the ends.
    roll.begin_px = i == 0 ? f.x_px.front() - 0.5 * dx
                           : 0.5 * (f.x_px[sig[i - 1].b] + f.x_px[s.a]);
    roll.end_px = i + 1 == sig.size() ? f.x_px.back() + 0.5 * dx : 0.5 * (f.x_px[s.b] + f.x_px[sig[i + 1].a]);
    double circ = 0;
    for (int ix = s.a; ix <= s.b; ++ix)
      for (int iz = 0; iz < nz; ++iz) {
        const double v = w[static_cast<std::size_t>(iz) * nx + ix];
        if (!std::isnan(v)) circ += v * dx * dz;
      }
    roll.strength_px2_s = circ;
    r.rolls.push_back(roll);
  }
  r.determined = true;
  return r;
}

namespace {

// Hann-windowed f/2 component of a column's height signal: the complex amplitude
// whose sign (after a common phase) flips across each node of a standing wave. The
// signal is the one symmetry decides with: the bed's centre of mass in the container
// frame when the base is known (a lab-frame surface of grains jumps with single
// flying grains, issue 16), else the surface height.
std::complex<double> half_line(const ColumnSignals& s, int c, double fps, double shake_hz, bool container_frame) {
  const std::int64_t n = s.frames;
  if (n < 2 || !(shake_hz > 0) || !(fps > 0)) return {0, 0};
  const std::size_t need = static_cast<std::size_t>(n) * static_cast<std::size_t>(s.columns);
  const std::vector<float>& h_px = container_frame && s.bed_com_px.size() == need ? s.bed_com_px : s.surface_px;
  double mean = 0;
  for (std::int64_t t = 0; t < n; ++t) mean += h_px[static_cast<std::size_t>(t) * s.columns + c];
  mean /= n;
  std::complex<double> a{0, 0};
  double wsum = 0;
  const double om = std::numbers::pi * shake_hz / fps;  // rad per frame at f/2
  for (std::int64_t t = 0; t < n; ++t) {
    const double w = 0.5 - 0.5 * std::cos(2 * std::numbers::pi * t / (n - 1));
    const double h = h_px[static_cast<std::size_t>(t) * s.columns + c] - mean;
    a += w * h * std::polar(1.0, -om * t);
    wsum += w;
  }
  return 2.0 * a / wsum;
}

void find_nodes(PatternSegment& seg, std::vector<ColumnPattern>& cols, const ColumnSignals& sig, double fps,
                double shake_hz, bool container_frame) {
  // A segment's edge column next to another segment holds both states (a gas's
  // large surface excursions beside the wave): it takes no part in the phase or
  // the nodes.
  const int c0 = seg.first_column + (seg.first_column > 0 ? 1 : 0);
  const int c1 = seg.last_column - (seg.last_column + 1 < static_cast<int>(cols.size()) ? 1 : 0);
  if (c1 - c0 < 1) return;
  std::vector<std::complex<double>> a;
  // Common phase: a standing wave's columns have phases phi or phi + pi, so their
  // squares share 2 phi. Unit weights, so that no single column sets the phase.
  std::complex<double> vote{0, 0};
  for (int c = c0; c <= c1; ++c) {
    a.push_back(sig.columns > c ? half_line(sig, c, fps, shake_hz, container_frame) : std::complex<double>{});
    if (std::abs(a.back()) > 0) vote += a.back() * a.back() / std::norm(a.back());
  }
  const std::complex<double> ph = std::polar(1.0, -0.5 * std::arg(vote));
  std::vector<double> re, mag;
  for (std::size_t i = 0; i < a.size(); ++i) {
    re.push_back((a[i] * ph).real());
    mag.push_back(std::fabs(re.back()));
    cols[static_cast<std::size_t>(c0) + i].wave_amplitude_px = re.back();
  }
  // A node: the signed amplitude changes sign between two columns each at least
  // 0.35 x the median amplitude (about a quarter of the largest for a sampled
  // cosine; hysteresis against noise near a node, robust to one outlying column).
  std::nth_element(mag.begin(), mag.begin() + mag.size() / 2, mag.end());
  const double thr = 0.35 * mag[mag.size() / 2];
  int last = -1;
  for (int i = 0; i < static_cast<int>(re.size()); ++i) {
    if (std::fabs(re[i]) < thr) continue;
    if (last >= 0 && (re[i] > 0) != (re[last] > 0)) {
      // Zero crossing between last and i: the pair of neighbours straddling zero.
      int j = last;
      while (j + 1 < i && (re[j + 1] > 0) == (re[last] > 0)) ++j;
      const auto& ca = cols[static_cast<std::size_t>(c0 + j)];
      const auto& cb = cols[static_cast<std::size_t>(c0 + j + 1)];
      const double x0 = 0.5 * (ca.begin_px + ca.end_px), x1 = 0.5 * (cb.begin_px + cb.end_px);
      const double t = re[j] / (re[j] - re[j + 1]);
      seg.node_x_px.push_back(x0 + std::clamp(t, 0.0, 1.0) * (x1 - x0));
    }
    last = i;
  }
  seg.nodes = static_cast<int>(seg.node_x_px.size());
  if (seg.nodes >= 2)
    seg.wavelength_px = 2 * (seg.node_x_px.back() - seg.node_x_px.front()) / (seg.nodes - 1);
}

// Whether the f/2 component of the given columns (left to right), projected on their
// common phase, changes sign between two columns each at least 0.35 x the median
// amplitude: find_nodes' test, over columns that may lie in several segments.
bool f2_sign_changes(const std::vector<int>& columns, const ColumnSignals& sig, double fps, double shake_hz,
                     bool container_frame) {
  std::vector<std::complex<double>> a;
  std::complex<double> vote{0, 0};
  for (int c : columns) {
    a.push_back(sig.columns > c ? half_line(sig, c, fps, shake_hz, container_frame) : std::complex<double>{});
    if (std::abs(a.back()) > 0) vote += a.back() * a.back() / std::norm(a.back());
  }
  if (a.size() < 2) return false;
  const std::complex<double> ph = std::polar(1.0, -0.5 * std::arg(vote));
  std::vector<double> re, mag;
  for (const auto& v : a) re.push_back((v * ph).real()), mag.push_back(std::fabs(re.back()));
  std::nth_element(mag.begin(), mag.begin() + mag.size() / 2, mag.end());
  const double thr = 0.35 * mag[mag.size() / 2];
  int last = -1;
  for (int i = 0; i < static_cast<int>(re.size()); ++i) {
    if (std::fabs(re[i]) < thr) continue;
    if (last >= 0 && (re[i] > 0) != (re[last] > 0)) return true;
    last = i;
  }
  return false;
}

std::vector<PatternSegment> make_segments(std::vector<ColumnPattern>& cols, int min_cols) {
  auto runs = [&] {
    std::vector<PatternSegment> s;
    for (int c = 0; c < static_cast<int>(cols.size()); ++c) {
      if (s.empty() || s.back().label != cols[c].label) {
        PatternSegment g;
        g.label = cols[c].label;
        g.first_column = g.last_column = c;
        s.push_back(g);
      } else {
        s.back().last_column = c;
      }
    }
    return s;
  };
  auto s = runs();
  // A short run between two runs of one label takes that label (a stray column).
  for (std::size_t i = 1; i + 1 < s.size(); ++i)
    if (s[i].last_column - s[i].first_column + 1 < min_cols && s[i - 1].label == s[i + 1].label)
      for (int c = s[i].first_column; c <= s[i].last_column; ++c) cols[c].label = s[i - 1].label;
  s = runs();
  for (auto& g : s) {
    g.begin_px = cols[g.first_column].begin_px;
    g.end_px = cols[g.last_column].end_px;
  }
  return s;
}

// Whether the mean flow moves the column at x: the nearest grid column's speed is at
// least `fraction` of the fastest column's (and there are rolls).
bool moving_layer(const RollResult& rolls, double x, double fraction) {
  if (rolls.rolls.empty() || rolls.column_x_px.empty()) return false;
  std::size_t k = 0;
  double fastest = 0;
  for (std::size_t i = 0; i < rolls.column_x_px.size(); ++i) {
    fastest = std::max(fastest, rolls.column_speed_px_s[i]);
    if (std::fabs(rolls.column_x_px[i] - x) < std::fabs(rolls.column_x_px[k] - x)) k = i;
  }
  return fastest > 0 && rolls.column_speed_px_s[k] >= fraction * fastest;
}

const char* run_name(PatternLabel l) {
  switch (l) {
    case PatternLabel::kGas: return "Gas";
    case PatternLabel::kCluster: return "Cluster";
    case PatternLabel::kSolid: return "Solid";
    default: return to_string(l);
  }
}

std::string run_name(const PatternResult& r, int min_cols) {
  if (!r.determined) return "undetermined";
  std::vector<std::pair<int, PatternLabel>> by;  // columns, label
  for (int i = 1; i <= 7; ++i) {
    int n = 0;
    for (const auto& s : r.segments)
      if (s.label == static_cast<PatternLabel>(i) && s.last_column - s.first_column + 1 >= min_cols)
        n += s.last_column - s.first_column + 1;
    if (n > 0) by.emplace_back(n, static_cast<PatternLabel>(i));
  }
  if (by.empty()) return "undetermined";
  std::sort(by.begin(), by.end(), [](auto& a, auto& b) { return a.first > b.first; });
  auto has = [&](PatternLabel l) {
    return std::any_of(by.begin(), by.end(), [&](auto& p) { return p.second == l; });
  };
  if (has(PatternLabel::kConvection)) {
    const std::string n = std::to_string(r.rolls.rolls.size()) + (r.rolls.rolls.size() == 1 ? " roll" : " rolls");
    return has(PatternLabel::kLeidenfrost) ? "partial convection (" + n + " + LS)" : "convection (" + n + ")";
  }
  if (by.size() == 1) return to_string(by[0].second);  // "solid", "BB", "UW", "LS", "gas", "cluster"
  // The study's order: the dense state first, then the gas ("UW+Gas", "Gas+Cluster").
  std::string name;
  if (has(PatternLabel::kCluster) && has(PatternLabel::kGas) && by.size() == 2) return "Gas+Cluster";
  for (const auto& [n, l] : by)
    if (l != PatternLabel::kGas) name += (name.empty() ? "" : "+") + std::string(run_name(l));
  if (has(PatternLabel::kGas)) name += "+Gas";
  return name;
}

}  // namespace

PatternResult label_patterns(const SymmetryResult& sym, const ColumnSignals& sig, const ColumnProfiles& prof,
                             const MeanFlow& flow, const PatternOptions& o, double shake_hz) {
  o.validate();
  if (prof.columns != static_cast<int>(sym.columns.size()))
    throw Error("patterns: the profiles have " + std::to_string(prof.columns) + " columns, the symmetry result " +
                std::to_string(sym.columns.size()) + " (the same --column-px is needed)");
  for (int c = 0; c < prof.columns; ++c)
    if (prof.edges[c].first != sym.columns[c].begin_px || prof.edges[c].second != sym.columns[c].end_px)
      throw Error("patterns: column " + std::to_string(c) + " spans different pixels in the profiles and the "
                  "symmetry result");
  PatternResult r;
  r.width_px = prof.edges.empty() ? 0 : prof.edges.back().second;
  // Undetermined for the whole run, with the reason.
  if (sym.periods < o.min_periods)
    r.reasons.push_back("too few periods: " + num(sym.periods) + " drive periods recorded, at least " +
                        num(o.min_periods) + " needed (--min-periods)");
  if (sym.frames_per_period < o.min_frames_per_period)
    r.reasons.push_back("too few frames per period: " + num(sym.frames_per_period) + ", at least " +
                        num(o.min_frames_per_period) + " needed (the motion within a period is not resolved)");
  if (r.reasons.empty() && !sym.determined)
    for (const auto& w : sym.warnings) r.reasons.push_back("symmetry: " + w);
  if (prof.frames == 0 || prof.frames_with_base < o.min_base_fraction * prof.frames)
    r.reasons.push_back("no base in view in " + std::to_string(prof.frames - prof.frames_with_base) + " of " +
                        std::to_string(prof.frames) +
                        " frames: the container-frame solid-fraction profile cannot be measured (give the base "
                        "position: a simulation file, or --base-row)");
  r.determined = r.reasons.empty();
  r.rolls = find_rolls(flow, o, shake_hz);
  if (r.rolls.given && !r.rolls.determined) r.reasons.push_back("rolls not counted: " + r.rolls.reason);
  const int nb = prof.bins;
  for (int c = 0; c < prof.columns; ++c) {
    ColumnPattern p;
    p.begin_px = prof.edges[c].first;
    p.end_px = prof.edges[c].second;
    p.temporal = sym.columns[c].cls;
    const double* f = &prof.fraction[static_cast<std::size_t>(c) * nb];
    int pk = 0;
    for (int b = 1; b < nb; ++b)
      if (f[b] > f[pk]) pk = b;
    p.peak_fraction = f[pk];
    p.peak_height_px = (pk + 0.5) * prof.bin_px;
    // The inversion on the line density where there is one (a deep cell: its ratios
    // are ratios of volume fraction, coverage's are not), else on the solid fraction.
    // The lowest half diameter is left out: spheres touching a plane fill little of
    // it in any dense state (a wall layer), which is not a dilute layer.
    const bool by_line = prof.line_density.size() == prof.fraction.size() && !prof.line_density.empty();
    const double* g = by_line ? &prof.line_density[static_cast<std::size_t>(c) * nb] : f;
    int gk = 0;
    for (int b = 1; b < nb; ++b)
      if (g[b] > g[gk]) gk = b;
    const int b0 = static_cast<int>(std::ceil(0.5 * o.diameter_px / prof.bin_px - 1e-9));
    double lo = g[gk];
    for (int b = b0; b < gk; ++b) lo = std::min(lo, g[b]);
    p.inversion = g[gk] > 0 ? 1 - lo / g[gk] : 0;
    p.floating = prof.floating.empty() ? 0 : prof.floating[c];
    p.com_sd_px = prof.com_sd_px.empty() ? 0 : prof.com_sd_px[c];
    p.dense_frames = prof.dense_frames.empty() ? 0 : prof.dense_frames[c];
    using L = PatternLabel;
    using T = TemporalClass;
    if (!r.determined) {
      p.reason = r.reasons.front();
    } else {
      const double md = std::fabs(p.peak_fraction - o.dense_fraction) / o.dense_fraction;
      const bool dense = p.peak_fraction >= o.dense_fraction;
      const bool floats = p.floating >= o.floating_fraction && p.inversion >= o.inversion_depth;
      const double mf = std::min(margin(p.floating, o.floating_fraction, 1 - o.floating_fraction),
                                 margin(p.inversion, o.inversion_depth, 1 - o.inversion_depth));
      const double sc = sym.columns[c].confidence;
      if (!dense) {
        p.label = L::kGas;
        p.confidence = std::min(1.0, md);
      } else if (floats) {
        p.label = L::kLeidenfrost;
        p.confidence = std::min(std::min(1.0, md), mf);
      } else if (p.temporal == T::kPeriod2) {
        p.label = L::kWave;
        p.confidence = std::min(std::min(1.0, md), sc);
      } else if (p.temporal == T::kPeriod1 || p.temporal == T::kStatic) {
        const double lim = o.solid_motion_d * o.diameter_px;
        p.label = p.com_sd_px < lim ? L::kSolid : L::kBouncing;
        p.confidence = std::min({1.0, md, std::fabs(p.com_sd_px - lim) / lim});
      } else if (p.temporal == T::kAsynchronous) {
        p.label = L::kCluster;
        p.confidence = std::min(std::min(1.0, md), sc);
      } else {
        p.reason = "dense, but symmetry could not tell the column's period";
      }
      // Convection: a dense column inside a roll's extent; a floating layer (LS by its
      // profile) only where the mean flow moves it (RollResult::column_speed_px_s):
      // the study's convection rolls turn the density-inverted bed over, its
      // Leidenfrost state is still (rolls beside a still LS are "partial convection").
      // A dilute gas with a mean flow stays a gas.
      if (r.rolls.determined && p.label != L::kUndetermined && p.label != L::kGas) {
        const double x = 0.5 * (p.begin_px + p.end_px);
        const bool still = p.label == L::kLeidenfrost && !moving_layer(r.rolls, x, o.roll_fraction);
        double best = 0;
        for (const auto& roll : r.rolls.rolls) best = std::max(best, std::fabs(roll.vorticity_hz));
        for (const auto& roll : r.rolls.rolls)
          if (!still && x >= roll.begin_px && x < roll.end_px) {
            p.label = L::kConvection;
            p.confidence = best > 0 ? margin(std::fabs(roll.vorticity_hz) / best, o.roll_fraction,
                                             1 - o.roll_fraction)
                                    : 0;
          }
      }
    }
    p.raw_label = p.label;
    r.columns.push_back(p);
  }
  r.segments = make_segments(r.columns, o.min_segment_columns);
  for (auto& s : r.segments)
    if (s.label == PatternLabel::kWave) find_nodes(s, r.columns, sig, sym.fps, shake_hz, sym.container_frame);
  // The study's undulatory wave is a standing wave: its f/2 phase changes sign at
  // its nodes. A period-2 region without a node moves up and down in one piece, with
  // high and low flights in alternate periods: a period-doubled bouncing bed (the
  // inelastic ball's state above its period-doubling Gamma; docs/fidelity.md found
  // one at F = 5, Gamma = 9), not a UW. The study's names have no flat f/2 state, so
  // it is a BB (moves as one body) marked period-doubled; its columns keep their
  // period-2 class and raw label UW. A wave's node columns have little f/2 motion
  // and may be classed period-1, splitting one wave into node-free UW segments with
  // BB or solid runs between them; so the node test runs over each such group (UW,
  // BB and solid segments side by side, and runs narrower than min_segment_columns
  // between them): the group is a wave when any of its UW
  // segments has a node, or when the f/2 phase of its UW columns, on one common
  // phase, changes sign from one segment to the next.
  const auto period1 = [](PatternLabel l) { return l == PatternLabel::kBouncing || l == PatternLabel::kSolid; };
  // A run narrower than min_segment_columns (a node column the symmetry could not
  // class, a stray cluster column) does not end a group.
  const auto narrow = [&](const PatternSegment& s) { return s.last_column - s.first_column + 1 < o.min_segment_columns; };
  bool relabelled = false;
  for (std::size_t i = 0; i < r.segments.size();) {
    const PatternLabel li = r.segments[i].label;
    if (li != PatternLabel::kWave && !period1(li)) {
      ++i;
      continue;
    }
    std::size_t j = i;
    bool wave = false, any_uw = false;
    std::vector<int> inner;  // UW columns, less a segment's edge columns next to another segment
    for (; j < r.segments.size() && (r.segments[j].label == PatternLabel::kWave || period1(r.segments[j].label) ||
                                 narrow(r.segments[j])); ++j) {
      const auto& s = r.segments[j];
      if (s.label != PatternLabel::kWave) continue;
      any_uw = true;
      wave = wave || s.nodes > 0;
      const int c0 = s.first_column + (s.first_column > 0 ? 1 : 0);
      const int c1 = s.last_column - (s.last_column + 1 < static_cast<int>(r.columns.size()) ? 1 : 0);
      for (int c = c0; c <= c1; ++c) inner.push_back(c);
    }
    if (any_uw && !wave) wave = f2_sign_changes(inner, sig, sym.fps, shake_hz, sym.container_frame);
    if (any_uw && !wave) {
      for (std::size_t k = i; k < j; ++k)
        if (r.segments[k].label == PatternLabel::kWave)
          for (int c = r.segments[k].first_column; c <= r.segments[k].last_column; ++c)
            r.columns[static_cast<std::size_t>(c)].label = PatternLabel::kBouncing;
      relabelled = true;
    }
    i = j;
  }
  if (relabelled) {
    // Relabelling only turns UW into BB: a short run between two new BBs joins them;
    // the remaining UW segments keep their extents.
    r.segments = make_segments(r.columns, o.min_segment_columns);
    for (auto& s : r.segments)
      if (s.label == PatternLabel::kWave) find_nodes(s, r.columns, sig, sym.fps, shake_hz, sym.container_frame);
  }
  for (auto& s : r.segments) {
    if (s.label != PatternLabel::kBouncing) continue;
    int p2 = 0;
    for (int c = s.first_column; c <= s.last_column; ++c)
      p2 += r.columns[static_cast<std::size_t>(c)].temporal == TemporalClass::kPeriod2;
    s.period_doubled = 2 * p2 > s.last_column - s.first_column + 1;
  }
  r.name = run_name(r, o.min_segment_columns);
  r.min_segment_columns = o.min_segment_columns;
  return r;
}

namespace {
ProfileAccumulatorOptions profile_options(const PatternAnalysisOptions& o) {
  ProfileAccumulatorOptions p = o.profile;
  p.column_px = o.symmetry.column_px;
  p.region = o.symmetry.region;
  p.diameter_px = o.patterns.diameter_px;
  // The Leidenfrost measures weigh the picture as the temporal classes' bed signals do.
  p.line_density = p.line_density || o.symmetry.bed_line_density;
  if (o.symmetry.fps > 0 && o.symmetry.shake_hz > 0) p.frames_per_period = o.symmetry.fps / o.symmetry.shake_hz;
  return p;
}
// The temporal classes come from the same granular-bed analysis as `symmetry`
// (issue 16): the bed signals in the container frame with the particle diameter,
// and the two-sided threshold when the profiles use one (two species).
SymmetryOptions checked(const PatternAnalysisOptions& o) {
  if (!(o.symmetry.shake_hz > 0))
    throw Error("patterns: the drive frequency is needed (--shake-hz, or a simulation file that records it)");
  o.patterns.validate();
  SymmetryOptions s = o.symmetry;
  if (o.profile.two_sided) s.two_sided = true;
  if (o.patterns.diameter_px > 0 && !(s.grain_px > 0)) s.grain_px = o.patterns.diameter_px;
  if (o.patterns.diameter_px > 0 && !(s.bed_window_px > 0)) s.bed_window_px = 5 * o.patterns.diameter_px;  // as symmetry's --bed-window-d default
  return s;
}
}  // namespace

PatternAnalyzer::PatternAnalyzer(const PatternAnalysisOptions& options, int width, int height)
    : opt_(options), symmetry_(checked(options), width, height), profiles_(profile_options(options), width, height) {}

void PatternAnalyzer::add(ImageView<std::uint16_t> frame, int bit_depth, double base_row_px) {
  add(frame, bit_depth, base_row_px, std::nan(""));
}

void PatternAnalyzer::add(ImageView<std::uint16_t> frame, int bit_depth, double base_row_px, double lid_row_px) {
  symmetry_.add(frame, bit_depth, base_row_px, lid_row_px);
  const BinarizeOptions& bo = opt_.symmetry.binarize;
  const double full = static_cast<double>((1u << bit_depth) - 1u);
  // Levels from the analysed rows' histogram, as the symmetry analysis takes them.
  const Strip& rg = opt_.symmetry.region;
  const ImageView<std::uint16_t> reg =
      rg.rows() > 0 ? frame.sub({0, rg.row_begin, frame.width(), rg.rows()}) : frame;
  if (opt_.profile.two_sided) {
    // Same rule as the two-sided threshold of issue 16's symmetry signals, here for
    // the profiles (one species alone would halve the solid fraction of a mixed bed
    // and fake an inversion where the dark species sinks).
    const auto h = detail::fast_histogram(reg, bit_depth);
    int mode = 0;
    for (int v = 1; v < static_cast<int>(h.size()); ++v)
      if (h[v] > h[mode]) mode = v;
    std::vector<std::uint64_t> folded(h.size(), 0);
    for (int v = 0; v < static_cast<int>(h.size()); ++v) folded[static_cast<std::size_t>(std::abs(v - mode))] += h[v];
    const int half = otsu_level(folded);
    profiles_.add(frame, mode - half, mode + half, base_row_px);
  } else if (bo.method != ThresholdMethod::kAdaptive && bo.open_radius_px == 0 && bo.close_radius_px == 0) {
    // vision::binarize's rule (solid: v > level; with invert: v <= level), applied
    // inline: the binary image would cost a write and a read of every pixel.
    const double level = bo.method == ThresholdMethod::kFixed
                             ? bo.level * full
                             : static_cast<double>(otsu_level(detail::fast_histogram(reg, bit_depth)));
    if (bo.invert)
      profiles_.add(frame, std::floor(level) + 1, INFINITY, base_row_px);
    else
      profiles_.add(frame, -1, level, base_row_px);
  } else {
    binarize(frame, bit_depth, bo, binary_);
    profiles_.add(binary_.view(), base_row_px);
  }
}

PatternResult PatternAnalyzer::finish(const MeanFlow& flow, SymmetryResult* symmetry_out) const {
  const SymmetryResult sym = symmetry_.finish();
  PatternResult r = label_patterns(sym, symmetry_.signals(), profiles_.result(), flow, opt_.patterns,
                                   opt_.symmetry.shake_hz);
  if (symmetry_out) *symmetry_out = sym;
  return r;
}

std::string summarize(const PatternResult& r, double d) {
  std::string s = r.name;
  if (!r.determined) return s + ": " + (r.reasons.empty() ? std::string("no reason recorded") : r.reasons.front());
  std::vector<const PatternSegment*> segs;
  for (const auto& g : r.segments) segs.push_back(&g);
  std::stable_sort(segs.begin(), segs.end(),
                   [](auto* a, auto* b) { return a->end_px - a->begin_px > b->end_px - b->begin_px; });
  const double u = d > 0 ? d : 1.0;
  const char* unit = d > 0 ? " d" : " px";
  std::string parts;
  int narrow = 0;
  for (const auto* g : segs) {
    if (g->label == PatternLabel::kUndetermined || g->last_column - g->first_column + 1 < r.min_segment_columns) {
      ++narrow;
      continue;
    }
    char b[200];
    std::snprintf(b, sizeof b, "%s x = %s\xE2\x80\x93%s%s (%.0f %%)", to_string(g->label), num(g->begin_px / u).c_str(),
                  num(g->end_px / u).c_str(), unit, 100.0 * (g->end_px - g->begin_px) / std::max(1.0, r.width_px));
    parts += (parts.empty() ? "" : ", ") + std::string(b);
    if (g->label == PatternLabel::kBouncing && g->period_doubled) parts += ", period-2 without a node";
    if (g->label == PatternLabel::kWave && g->nodes > 0) {
      parts += ", " + std::to_string(g->nodes) + (g->nodes == 1 ? " node" : " nodes");
      if (g->wavelength_px > 0) parts += ", wavelength " + num(g->wavelength_px / u) + unit;
    }
  }
  if (narrow)
    parts += " (and " + std::to_string(narrow) + (narrow == 1 ? " narrower or undetermined run)" : " narrower or undetermined runs)");
  return s + ": " + parts;
}

}  // namespace shakelab::vision
