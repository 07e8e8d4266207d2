#include "shakelab/sim/particle_symmetry.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "shakelab/vision/error.hpp"

namespace shakelab::sim {

void ParticleSymmetryOptions::validate() const {
  if (!(window_d >= 0) || !std::isfinite(window_d)) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%g", window_d);
    throw Error(std::string("particle truth window_d ") + buf + ": expected a width >= 0 particle diameters");
  }
}

ParticleSymmetry particle_symmetry(const SimFile& file, const Camera& camera,
                                   const std::vector<vision::ColumnMeasures>& columns,
                                   const std::vector<std::int64_t>& frame_index,
                                   const vision::SymmetryOptions& o, const ParticleSymmetryOptions& po) {
  po.validate();
  ParticleSymmetry t;
  const int nc = static_cast<int>(columns.size());
  const std::int64_t nf = static_cast<std::int64_t>(frame_index.size());
  t.columns = nc;
  t.frames = nf;
  t.window_px = po.window_d * camera.diameter_px;
  // Window per column in lab x (m): centred on the column, at least the column.
  std::vector<double> x_lo(static_cast<std::size_t>(nc)), x_hi(static_cast<std::size_t>(nc));
  for (int c = 0; c < nc; ++c) {
    const double a = columns[c].begin_px + po.roi_x_px, b = columns[c].end_px + po.roi_x_px;
    const double mid = 0.5 * (a + b), half = 0.5 * std::max(b - a, t.window_px);
    x_lo[c] = (mid - half - camera.x0_px) / camera.px_per_m;
    x_hi[c] = (mid + half - camera.x0_px) / camera.px_per_m;
  }
  t.com_px.assign(static_cast<std::size_t>(nc * nf), 0.0f);
  t.com_all_px.assign(static_cast<std::size_t>(nc * nf), 0.0f);
  t.count.assign(static_cast<std::size_t>(nc * nf), 0);
  std::vector<float> xyz;
  std::vector<double> mass(static_cast<std::size_t>(nc)), moment(static_cast<std::size_t>(nc));
  // Per column, the particles' centre heights (px above the base) of one frame.
  std::vector<std::vector<double>> heights(static_cast<std::size_t>(nc));
  const double d_px = camera.diameter_px;
  const int g = std::max(1, static_cast<int>(std::lround(d_px)));
  std::vector<double> hist, prefix;
  const auto& box = file.box_z_m();
  for (std::int64_t i = 0; i < nf; ++i) {
    const std::int64_t f = frame_index[i];
    if (f < 0 || f >= file.frame_count())
      throw Error("'" + file.path() + "': frame " + std::to_string(f) + " is not among its " +
                  std::to_string(file.frame_count()) + " snapshots");
    file.read_positions(f, xyz);
    std::fill(mass.begin(), mass.end(), 0.0);
    std::fill(moment.begin(), moment.end(), 0.0);
    for (auto& h : heights) h.clear();
    const double zb = box[static_cast<std::size_t>(f)];
    const std::size_t n = xyz.size() / 3;
    // Columns are ordered along x: the windows containing x form one range.
    for (std::size_t p = 0; p < n; ++p) {
      const double x = xyz[3 * p], z = (xyz[3 * p + 2] - zb) * camera.px_per_m;
      const int first = static_cast<int>(std::lower_bound(x_hi.begin(), x_hi.end(), x) - x_hi.begin());
      for (int c = first; c < nc && x_lo[c] <= x; ++c) {
        if (x >= x_hi[c]) continue;
        mass[c] += 1;
        moment[c] += z;
        heights[static_cast<std::size_t>(c)].push_back(z);
      }
    }
    for (int c = 0; c < nc; ++c) {
      const std::size_t k = static_cast<std::size_t>(i) * nc + c;
      t.count[k] = static_cast<std::int32_t>(mass[c]);
      t.com_all_px[k] = mass[c] > 0 ? static_cast<float>(moment[c] / mass[c]) : 0.0f;
      // The dense bed, as the image's bed signal defines it: the count of centres
      // per px of height, smoothed over a grain; from the base up, the lowest dense
      // height, then the first gap of a grain where it is below dense_fraction of
      // its largest value. The centre of mass of the particles below that surface
      // + half a grain: a sparse gas above the bed does not move it.
      const auto& hs = heights[static_cast<std::size_t>(c)];
      if (hs.empty()) continue;
      const double top = *std::max_element(hs.begin(), hs.end());
      const int nz = std::max(1, static_cast<int>(std::ceil(top)) + 1);
      hist.assign(static_cast<std::size_t>(nz), 0.0);
      for (double z : hs) hist[static_cast<std::size_t>(std::clamp(static_cast<int>(std::floor(z)), 0, nz - 1))] += 1;
      prefix.assign(static_cast<std::size_t>(nz) + 1, 0.0);
      for (int z = 0; z < nz; ++z) prefix[z + 1] = prefix[z] + hist[z];
      auto smooth = [&](int z) {
        const int a = std::clamp(z - g / 2, 0, nz), b = std::clamp(z - g / 2 + g, 0, nz);
        return prefix[b] - prefix[a];
      };
      double fill = 0;
      for (int z = 0; z < nz; ++z) fill = std::max(fill, smooth(z));
      const double half = o.dense_fraction * fill;
      int z = 0;
      while (z < nz && smooth(z) < half) ++z;
      int surf = z;
      for (; z < nz; ++z) {
        if (smooth(z) < half) {
          int q = 1;
          while (q < g && z + q < nz && smooth(z + q) < half) ++q;
          if (q >= g || z + q >= nz) break;
          continue;
        }
        surf = z;
      }
      // Particle centres up to the surface + half a grain (as the image keeps solid
      // pixels up to half a grain above its surface, i.e. grains centred near it).
      const double lim = surf + 1 + 0.5 * d_px;
      double mm = 0, mo = 0;
      for (double h : hs)
        if (h <= lim) mm += 1, mo += h;
      t.com_px[k] = mm > 0 ? static_cast<float>(mo / mm) : 0.0f;
    }
  }
  // Measures and classes, as the image's bed signal.
  auto& r = t.result;
  r.container_frame = true;
  r.fps = o.fps;
  r.shake_hz = o.shake_hz;
  r.frames = nf;
  r.min_segment_columns = o.min_segment_columns;
  if (o.shake_hz > 0) {
    r.frames_per_period = o.fps / o.shake_hz;
    r.periods = nf / r.frames_per_period;
  }
  r.determined = o.shake_hz > 0 && r.periods >= o.min_periods && r.frames_per_period >= o.min_frames_per_period;
  if (!r.determined) r.warnings.push_back("particle truth: too few periods or frames per period, or f unknown");
  std::unique_ptr<vision::SeriesMeasurer> meas;
  if (o.shake_hz > 0) meas = std::make_unique<vision::SeriesMeasurer>(nf, o.fps, o.shake_hz, o.drift_fraction);
  std::vector<double> h(static_cast<std::size_t>(nf));
  const double static_px = o.static_bed_grains * camera.diameter_px;
  for (int c = 0; c < nc; ++c) {
    vision::ColumnMeasures cm;
    cm.begin_px = columns[c].begin_px;
    cm.end_px = columns[c].end_px;
    if (meas) {
      for (std::int64_t i = 0; i < nf; ++i) h[i] = t.com_px[static_cast<std::size_t>(i) * nc + c];
      const vision::SeriesMeasures s = meas->measure(h);
      cm.similarity_1 = s.similarity_1;
      cm.similarity_2 = s.similarity_2;
      cm.bed_motion_px = s.motion_rms;
      cm.power_half = s.power_half;
      cm.power_1 = s.power_1;
      cm.power_2 = s.power_2;
      cm.broadband = s.broadband;
    }
    if (r.determined) vision::classify_column(cm, o, cm.bed_motion_px, static_px);
    r.columns.push_back(cm);
  }
  r.segments = vision::segment_columns(r.columns, o.min_segment_columns);
  return t;
}

void write_particle_symmetry(vision::H5Writer& h5, const std::string& g, const ParticleSymmetry& t, double agreement) {
  using vision::Attrs;
  h5.create_group(g);
  const auto& cols = t.result.columns;
  const std::size_t nc = cols.size();
  std::vector<std::int8_t> cls(nc), raw(nc);
  std::vector<float> s1(nc), s2(nc), ph(nc), p1(nc), p2(nc), bb(nc), mot(nc);
  for (std::size_t i = 0; i < nc; ++i) {
    cls[i] = static_cast<std::int8_t>(cols[i].cls);
    raw[i] = static_cast<std::int8_t>(cols[i].raw_cls);
    s1[i] = static_cast<float>(cols[i].similarity_1);
    s2[i] = static_cast<float>(cols[i].similarity_2);
    ph[i] = static_cast<float>(cols[i].power_half);
    p1[i] = static_cast<float>(cols[i].power_1);
    p2[i] = static_cast<float>(cols[i].power_2);
    bb[i] = static_cast<float>(cols[i].broadband);
    mot[i] = static_cast<float>(cols[i].bed_motion_px);
  }
  const std::string codes = "0 undetermined, 1 static, 2 period-1, 3 period-2, 4 asynchronous";
  auto frac = [](const char* def) {
    return Attrs{{"units", std::string("fraction (dimensionless)")}, {"definition", std::string(def)}};
  };
  h5.write(g + "/class", cls, {{"units", std::string("code")}, {"codes", codes},
                               {"definition", std::string("class from the particles, after segment clean-up")}});
  h5.write(g + "/raw_class", raw, {{"units", std::string("code")}, {"codes", codes}});
  h5.write(g + "/similarity_1", s1, frac("S(tau) of the particles' centre-of-mass height in the column's window"));
  h5.write(g + "/similarity_2", s2, frac("S(2 tau), as similarity_1"));
  h5.write(g + "/power_half", ph, frac("fraction of the centre-of-mass power in the line at f/2"));
  h5.write(g + "/power_1", p1, frac("fraction in the line at f"));
  h5.write(g + "/power_2", p2, frac("fraction in the line at 2f"));
  h5.write(g + "/broadband", bb, frac("fraction outside all lines k f/2, k = 1..8"));
  h5.write(g + "/motion_px", mot, {{"units", std::string("px")},
                                   {"definition", std::string("sqrt(lag-1-frame autocovariance) of the centre of mass")}});
  if (t.frames > 0 && nc > 0) {
    const std::vector<hsize_t> dims{static_cast<hsize_t>(t.frames), static_cast<hsize_t>(nc)};
    h5.write(g + "/com_height_px", t.com_px.data(), dims,
             {{"axes", std::string("frame, column")}, {"units", std::string("px")},
              {"definition", std::string("centre-of-mass height above the base (box frame) of the particles of the "
                                         "column's window in its dense bed (the deciding truth)")}});
    h5.write(g + "/com_all_height_px", t.com_all_px.data(), dims,
             {{"axes", std::string("frame, column")}, {"units", std::string("px")},
              {"definition", std::string("centre-of-mass height above the base of all particles in the window")}});
    h5.write(g + "/count", t.count.data(), dims,
             {{"axes", std::string("frame, column")}, {"units", std::string("particles")}});
  }
  h5.set_attrs(g, {{"window_px", t.window_px},
                   {"agreement", agreement},
                   {"definition", std::string("truth from particle positions; agreement = fraction of columns whose "
                                              "image class (/symmetry/class) equals class here")}});
}

double cell_depth_d(const SimHeader& header) {
  return header.particle_diameter_m > 0 ? header.box_depth_m / header.particle_diameter_m : std::nan("");
}

bool bed_line_density_for(const SimHeader& header) { return vision::bed_line_density_for_depth(cell_depth_d(header)); }

std::pair<int, int> cell_columns_px(const Camera& camera, const SimHeader& header) {
  const int a = std::clamp(static_cast<int>(std::lround(camera.x0_px)), 0, camera.width_px);
  const int b = std::clamp(static_cast<int>(std::lround(camera.column(header.box_length_m))), a, camera.width_px);
  return {a, b};
}

SimulationSymmetry analyse_simulation(const std::string& path, const RenderOptions& render,
                                      vision::SymmetryOptions o, double bed_window_d,
                                      const ParticleSymmetryOptions& po, bool mask_lid) {
  SimRenderer sr(path, render);
  const SimFile& file = sr.file();
  const Camera& cam = sr.camera();
  SimulationSymmetry out;
  out.diameter_px = cam.diameter_px;
  if (!(o.fps > 0)) o.fps = file.fps();
  if (!(o.shake_hz > 0)) o.shake_hz = file.header().shake_hz;
  if (!(o.grain_px > 0)) o.grain_px = cam.diameter_px;
  if (!(o.bed_window_px > 0)) o.bed_window_px = bed_window_d * cam.diameter_px;
  // Steel is darker, glass lighter than the background: two-sided whenever steel is
  // there (steel alone on the one-sided threshold would read the empty box as solid).
  if (!render.binary && file.header().n_steel > 0) o.two_sided = true;
  out.options = o;
  vision::Image<std::uint8_t> img;
  vision::Image<std::uint16_t> frame;
  std::unique_ptr<vision::SymmetryAnalyzer> a;
  std::vector<std::int64_t> index;
  const auto [x0, x1] = cell_columns_px(cam, file.header());
  for (std::int64_t f = 0; f < file.frame_count(); ++f) {
    sr.render(f, img);
    const int w = x1 - x0, h = img.height();
    if (!a) a = std::make_unique<vision::SymmetryAnalyzer>(o, w, h);
    frame.resize(w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) frame(x, y) = img(x0 + x, y);
    const double zb = file.box_z_m()[static_cast<std::size_t>(f)];
    a->add(frame.view(), 8, cam.row(zb), mask_lid ? cam.row(zb + file.header().box_height_m) : std::nan(""));
    index.push_back(f);
  }
  if (!a) throw Error("'" + path + "': no snapshots to analyse");
  out.image = a->finish();
  out.signals = a->signals();
  ParticleSymmetryOptions pt = po;
  pt.roi_x_px += x0;
  out.truth = particle_symmetry(file, cam, out.image.columns, index, o, pt);
  out.agreement = vision::class_agreement(out.image, out.truth.result);
  return out;
}

}  // namespace shakelab::sim
