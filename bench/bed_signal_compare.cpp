// bed_signal_compare: why does the image's bed signal lose period-2 motion that the
// particles have (docs/fidelity.md section 16)? For a simulation file with
// snapshots, compares per column (over the same 5 d windows and frames as
// `shakelab symmetry`'s particle truth):
//   image/coverage  the image's bed centre of mass as `symmetry` computes it (rows
//                   weighed by the window's covered fraction c; the lid masked);
//   img/cov+lid     the same with the lid's rows left in the bed (before session 9);
//   image/line      the same frames with rows weighed by -ln(1 - c)
//                   (SymmetryOptions::bed_line_density);
//   truth           the particle truth (centres of the dense bed);
//   truth/all       the centre of mass of all particles in the window;
//   parts/line      the particles drawn as the camera sees them, without the camera:
//                   per row the summed chord of every grain's disk over the window
//                   width (tau, the line-of-sight grain density), through the same
//                   dense-bed rule as the image (vision::detail::dense_bed);
//   parts/cover     the same with rows weighed by 1 - exp(-tau), the covered
//                   fraction randomly overlapping disks would leave (Boolean model):
//                   the depth-integrated picture's saturation alone, no rendering,
//                   no threshold.
// Prints, per block of --block-d diameters, the mean S(2 tau) and f/2 fraction of
// each signal, the mean per-column correlation of each with the truth, the mean
// dense-bed surface height (image, parts/line) and the particles' relative line
// density at the image's surface; then the fraction of columns whose class agrees
// with the truth, per signal (the rules and segment clean-up of `symmetry`).
//
//   bed_signal_compare SIM.h5 [--render-width W] [--column-d D] [--block-d B]
//                      [--dump-x-d X --dump CSV]
//
// --dump writes, for the column at X diameters, every frame's heights (px above
// the base) of every signal (for the docs' picture). Not CI.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "shakelab/sim/particle_symmetry.hpp"
#include "shakelab/sim/render.hpp"
#include "shakelab/sim/sim_file.hpp"
#include "shakelab/vision/error.hpp"
#include "shakelab/vision/symmetry.hpp"

namespace ss = shakelab::sim;
namespace sv = shakelab::vision;

namespace {

double pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const std::size_t n = a.size();
  double ma = 0, mb = 0;
  for (std::size_t i = 0; i < n; ++i) ma += a[i], mb += b[i];
  ma /= n, mb /= n;
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0.0;
}

struct Signal {
  std::string name;
  std::vector<float> v;  // frame-major [frame * nc + c]
  std::vector<sv::ColumnMeasures> cols;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr,
                 "usage: bed_signal_compare SIM.h5 [--render-width W] [--column-d D] [--block-d B] "
                 "[--dump-x-d X --dump CSV]\n");
    return 2;
  }
  try {
    const std::string path = argv[1];
    ss::RenderOptions render;
    double column_d = 1, block_d = 10, dump_x_d = -1;
    std::string dump;
    for (int a = 2; a + 1 < argc; a += 2) {
      const std::string k = argv[a], v = argv[a + 1];
      if (k == "--render-width") render.width_px = std::atoi(v.c_str());
      else if (k == "--column-d") column_d = std::atof(v.c_str());
      else if (k == "--block-d") block_d = std::atof(v.c_str());
      else if (k == "--dump-x-d") dump_x_d = std::atof(v.c_str());
      else if (k == "--dump") dump = v;
      else throw shakelab::Error("bed_signal_compare: unknown option '" + k + "'");
    }
    // The column width in px as `symmetry --column-d` sets it.
    ss::SimRenderer probe(path, render);
    const double d_px = probe.camera().diameter_px;
    sv::SymmetryOptions o;
    o.column_px = std::max(1, static_cast<int>(std::lround(column_d * d_px)));
    o.bed_line_density = false;
    // Before: coverage, lid rows in the bed (as up to session 8); then coverage and
    // line density with the lid masked.
    const auto cov0 = ss::analyse_simulation(path, render, o, 5, {}, false);
    const auto cov = ss::analyse_simulation(path, render, o);
    sv::SymmetryOptions ol = o;
    ol.bed_line_density = true;
    const auto lin = ss::analyse_simulation(path, render, ol);
    const auto lin0 = ss::analyse_simulation(path, render, ol, 5, {}, false);
    const auto& so = cov.options;  // as used (fps, f, grain, window)
    const int nc = cov.truth.columns;
    const std::int64_t nf = cov.truth.frames;

    // The particles drawn as disks, without the camera: chords per row over each
    // truth window (centres inside the window, as the truth counts them).
    const ss::SimFile& file = probe.file();
    const ss::Camera& cam = probe.camera();
    const auto [x0, x1] = ss::cell_columns_px(cam, file.header());
    (void)x1;
    const double r = 0.5 * d_px;
    const int g = std::max(1, static_cast<int>(std::lround(so.grain_px)));
    std::vector<double> xlo(nc), xhi(nc);
    for (int c = 0; c < nc; ++c) {
      const double a = cov.image.columns[c].begin_px + x0, b = cov.image.columns[c].end_px + x0;
      const double mid = 0.5 * (a + b), half = 0.5 * std::max(b - a, 5 * d_px);
      xlo[c] = (mid - half - cam.x0_px) / cam.px_per_m;
      xhi[c] = (mid + half - cam.x0_px) / cam.px_per_m;
    }
    Signal pl{"parts/line", std::vector<float>(static_cast<std::size_t>(nc * nf)), {}};
    Signal pc{"parts/cover", std::vector<float>(static_cast<std::size_t>(nc * nf)), {}};
    std::vector<float> pl_surf(static_cast<std::size_t>(nc * nf)), rel_at_img(static_cast<std::size_t>(nc * nf));
    std::vector<float> xyz;
    std::vector<std::vector<double>> zs(static_cast<std::size_t>(nc));
    std::vector<double> tau, cover, prefix, smooth;
    for (std::int64_t f = 0; f < nf; ++f) {
      file.read_positions(f, xyz);
      const double zb_m = file.box_z_m()[static_cast<std::size_t>(f)];
      for (auto& z : zs) z.clear();
      for (std::size_t p = 0; p < xyz.size() / 3; ++p) {
        const double x = xyz[3 * p], z = (xyz[3 * p + 2] - zb_m) * cam.px_per_m;
        for (int c = 0; c < nc; ++c)
          if (x >= xlo[c] && x < xhi[c]) zs[static_cast<std::size_t>(c)].push_back(z);
      }
      for (int c = 0; c < nc; ++c) {
        const auto& hz = zs[static_cast<std::size_t>(c)];
        double top = 0;
        for (double z : hz) top = std::max(top, z);
        const int n = static_cast<int>(std::ceil(top + r)) + 2;
        const double w_px = (xhi[c] - xlo[c]) * cam.px_per_m;
        tau.assign(static_cast<std::size_t>(n), 0.0);
        // Row y covers heights [n - y - 1, n - y) px above the base (zb = n).
        for (double z : hz) {
          const int ya = std::max(0, static_cast<int>(std::floor(n - (z + r)))),
                    yb = std::min(n - 1, static_cast<int>(std::floor(n - (z - r))));
          for (int y = ya; y <= yb; ++y) {
            const double dz = (n - y - 0.5) - z;
            if (std::fabs(dz) < r) tau[static_cast<std::size_t>(y)] += 2 * std::sqrt(r * r - dz * dz) / w_px;
          }
        }
        cover.resize(tau.size());
        for (std::size_t y = 0; y < tau.size(); ++y) cover[y] = -std::expm1(-tau[y]);
        const std::size_t k = static_cast<std::size_t>(f) * nc + c;
        const auto bl = sv::detail::dense_bed(tau.data(), n, n, g, so.grain_px, so.dense_fraction, prefix, smooth);
        // The particles' smoothed line density at the image's dense-bed surface,
        // as a fraction of its largest value (the truth's rule cuts at 0.5).
        const double zi = cov.signals.bed_surface_px[k];
        const int yi = std::clamp(static_cast<int>(std::floor(n - zi)), 0, n - 1);
        rel_at_img[k] = bl.fill > 0 ? static_cast<float>(smooth[static_cast<std::size_t>(yi)] / bl.fill) : 0.0f;
        pl.v[k] = static_cast<float>(bl.com_px);
        pl_surf[k] = static_cast<float>(bl.surface_px);
        const auto bc = sv::detail::dense_bed(cover.data(), n, n, g, so.grain_px, so.dense_fraction, prefix, smooth);
        pc.v[k] = static_cast<float>(bc.com_px);
      }
    }

    std::vector<Signal> sig;
    sig.push_back({"image/coverage", cov.signals.bed_com_px, {}});
    sig.push_back({"image/line", lin.signals.bed_com_px, {}});
    sig.push_back({"img/cov+lid", cov0.signals.bed_com_px, {}});
    sig.push_back({"truth", cov.truth.com_px, {}});
    sig.push_back({"truth/all", cov.truth.com_all_px, {}});
    sig.push_back(pl);
    sig.push_back(pc);
    sv::SeriesMeasurer meas(nf, so.fps, so.shake_hz, so.drift_fraction);
    const double stat = so.static_bed_grains * d_px;
    std::vector<double> h(static_cast<std::size_t>(nf)), ht(static_cast<std::size_t>(nf));
    for (auto& s : sig) {
      for (int c = 0; c < nc; ++c) {
        for (std::int64_t t = 0; t < nf; ++t) h[t] = s.v[static_cast<std::size_t>(t) * nc + c];
        const auto m = meas.measure(h);
        sv::ColumnMeasures cm;
        cm.begin_px = cov.image.columns[c].begin_px, cm.end_px = cov.image.columns[c].end_px;
        cm.similarity_1 = m.similarity_1, cm.similarity_2 = m.similarity_2, cm.bed_motion_px = m.motion_rms;
        cm.power_half = m.power_half, cm.power_1 = m.power_1, cm.power_2 = m.power_2, cm.broadband = m.broadband;
        if (cov.truth.result.determined) sv::classify_column(cm, so, m.motion_rms, stat);
        s.cols.push_back(cm);
      }
      sv::segment_columns(s.cols, so.min_segment_columns);
    }
    const auto& truth = sig[3];
    std::printf("%s: %d columns of %.1f px, %lld frames, f = %.4f Hz, d = %.2f px, window %.1f px\n", path.c_str(), nc,
                column_d * d_px, static_cast<long long>(nf), so.shake_hz, d_px, cov.truth.window_px);
    std::printf("agreement with the truth's classes (fraction of columns):");
    for (const auto& s : sig) {
      int same = 0;
      for (int c = 0; c < nc; ++c) same += s.cols[c].cls == truth.cols[c].cls;
      std::printf("  %s %.0f %%", s.name.c_str(), 100.0 * same / nc);
    }
    std::printf("\n  (`symmetry`'s own agreement, lid masked: coverage %.0f %%, line density %.0f %%; lid in the bed: "
                "coverage %.0f %%, line density %.0f %%)\n",
                100 * cov.agreement, 100 * lin.agreement, 100 * cov0.agreement, 100 * lin0.agreement);
    std::printf("per block: mean S(2tau) [f/2 fraction] of each signal; corr = mean per-column correlation with the "
                "truth;\n  surfaces (mean px above base): image, parts/line; rel = particles' line density at the "
                "image surface / its max (median)\n");
    std::printf("%-9s", "x (d)");
    for (const auto& s : sig) std::printf(" %16s", s.name.c_str());
    std::printf(" | corr: img/cov img/line t/all p/line p/cover | surf img p/line | rel\n");
    const int per = std::max(1, static_cast<int>(std::lround(block_d / column_d)));
    for (int b0 = 0; b0 < nc; b0 += per) {
      const int b1 = std::min(nc, b0 + per);
      std::printf("%4.0f-%-4.0f", b0 * column_d, b1 * column_d);
      for (const auto& s : sig) {
        double s2 = 0, ph = 0;
        for (int c = b0; c < b1; ++c) s2 += s.cols[c].similarity_2, ph += s.cols[c].power_half;
        std::printf("      %5.2f [%4.2f]", s2 / (b1 - b0), ph / (b1 - b0));
      }
      std::printf(" |");
      for (int i : {0, 1, 4, 5, 6}) {
        double cr = 0;
        for (int c = b0; c < b1; ++c) {
          for (std::int64_t t = 0; t < nf; ++t) {
            h[t] = sig[i].v[static_cast<std::size_t>(t) * nc + c];
            ht[t] = truth.v[static_cast<std::size_t>(t) * nc + c];
          }
          cr += pearson(h, ht);
        }
        std::printf(" %5.2f", cr / (b1 - b0));
      }
      double si = 0, sp = 0;
      std::vector<float> rel;
      for (int c = b0; c < b1; ++c)
        for (std::int64_t t = 0; t < nf; ++t) {
          const std::size_t k = static_cast<std::size_t>(t) * nc + c;
          si += cov.signals.bed_surface_px[k], sp += pl_surf[k];
          rel.push_back(rel_at_img[k]);
        }
      std::nth_element(rel.begin(), rel.begin() + rel.size() / 2, rel.end());
      const double cnt = static_cast<double>(b1 - b0) * nf;
      std::printf(" | %6.1f %6.1f | %4.2f\n", si / cnt, sp / cnt, rel[rel.size() / 2]);
    }
    if (!dump.empty() && dump_x_d >= 0) {
      const int c = std::clamp(static_cast<int>(dump_x_d / column_d), 0, nc - 1);
      FILE* out = std::fopen(dump.c_str(), "w");
      if (!out) throw shakelab::Error("--dump '" + dump + "': cannot write");
      std::fprintf(out, "frame,t_s,image_coverage,image_line,image_coverage_lid,truth,truth_all,parts_line,parts_cover,image_surface,"
                        "parts_line_surface\n");
      for (std::int64_t t = 0; t < nf; ++t) {
        const std::size_t k = static_cast<std::size_t>(t) * nc + c;
        std::fprintf(out, "%lld,%.6f", static_cast<long long>(t), t / so.fps);
        for (const auto& s : sig) std::fprintf(out, ",%.3f", s.v[k]);
        std::fprintf(out, ",%.3f,%.3f\n", cov.signals.bed_surface_px[k], pl_surf[k]);
      }
      std::fclose(out);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bed_signal_compare: %s\n", e.what());
    return 1;
  }
  return 0;
}
