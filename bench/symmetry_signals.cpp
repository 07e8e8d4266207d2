// symmetry_signals: which per-column signal decides best? For an output file of
// `shakelab symmetry` on a simulation file (which holds /symmetry/particles, the
// truth from the particles), measures every stored time signal of every column with
// the same definitions (vision::SeriesMeasurer), classifies it with the same rules
// (vision::classify_column, vision::segment_columns) and prints the fraction of
// columns whose class agrees with the particles' class, per signal.
//
//   symmetry_signals SYM.h5 [SYM2.h5 ...]
//
// Results: docs/symmetry.md, "Which signals decide".
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "shakelab/vision/error.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/symmetry.hpp"

namespace sv = shakelab::vision;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: symmetry_signals SYM.h5 [...]\n");
    return 2;
  }
  try {
    for (int a = 1; a < argc; ++a) {
      sv::H5Reader h5(argv[a]);
      const auto truth_cls = h5.read<std::int8_t>("/symmetry/particles/class");
      const double fps = h5.attr_double("/symmetry", "fps"), hz = h5.attr_double("/symmetry", "shake_hz");
      const double grain = h5.attr_double("/symmetry", "grain_px");
      std::printf("%s (%zu columns; particles: ", argv[a], truth_cls.size());
      for (int c = 0; c <= 4; ++c) {
        int k = 0;
        for (auto v : truth_cls) k += v == c;
        if (k) std::printf("%d %s ", k, sv::to_string(static_cast<sv::TemporalClass>(c)));
      }
      std::printf(")\n");
      std::printf("  %-24s %9s   image classes\n", "signal", "agreement");
      sv::SymmetryOptions o;
      o.fps = fps;
      o.shake_hz = hz;
      for (const char* name : {"bed_com_height_px", "bed_surface_height_px", "com_height_px", "surface_height_px",
                               "strip_intensity"}) {
        std::vector<hsize_t> dims;
        const auto v = h5.read<float>(std::string("/symmetry/signals/") + name, &dims);
        const auto nf = static_cast<std::int64_t>(dims[0]);
        const int nc = static_cast<int>(dims[1]);
        sv::SeriesMeasurer m(nf, fps, hz, o.drift_fraction);
        sv::SymmetryResult r;
        std::vector<double> h(static_cast<std::size_t>(nf));
        // Static threshold in the signal's units: a grain fraction for heights; for
        // the intensity (fraction of full scale) the block rule's 0.005.
        const double stat = std::string(name) == "strip_intensity" ? o.static_motion : o.static_bed_grains * grain;
        for (int c = 0; c < nc; ++c) {
          for (std::int64_t t = 0; t < nf; ++t) h[t] = v[static_cast<std::size_t>(t) * nc + c];
          const auto s = m.measure(h);
          sv::ColumnMeasures cm;
          cm.begin_px = c, cm.end_px = c + 1;
          cm.similarity_1 = s.similarity_1, cm.similarity_2 = s.similarity_2, cm.bed_motion_px = s.motion_rms;
          cm.power_half = s.power_half, cm.power_1 = s.power_1, cm.power_2 = s.power_2, cm.broadband = s.broadband;
          sv::classify_column(cm, o, s.motion_rms, stat);
          r.columns.push_back(cm);
        }
        sv::segment_columns(r.columns, o.min_segment_columns);
        int same = 0, count[5] = {0, 0, 0, 0, 0};
        for (int c = 0; c < nc; ++c) {
          same += static_cast<int>(r.columns[c].cls) == truth_cls[static_cast<std::size_t>(c)];
          ++count[static_cast<int>(r.columns[c].cls)];
        }
        std::printf("  %-24s %8.0f %%   ", name, 100.0 * same / nc);
        for (int c = 0; c <= 4; ++c)
          if (count[c]) std::printf("%d %s ", count[c], sv::to_string(static_cast<sv::TemporalClass>(c)));
        std::printf("\n");
      }
      // The grey-level block similarity as stored (with the bed's f/2 line).
      const auto p1 = h5.read<float>("/symmetry/pixel_similarity_1"), p2 = h5.read<float>("/symmetry/pixel_similarity_2");
      const auto ph = h5.read<float>("/symmetry/power_half");
      sv::SymmetryResult r;
      for (std::size_t c = 0; c < p1.size(); ++c) {
        sv::ColumnMeasures cm;
        cm.similarity_1 = p1[c], cm.similarity_2 = p2[c], cm.power_half = ph[c], cm.bed_motion_px = 1;
        sv::classify_column(cm, o, 1, 0);
        r.columns.push_back(cm);
      }
      sv::segment_columns(r.columns, o.min_segment_columns);
      int same = 0;
      for (std::size_t c = 0; c < p1.size(); ++c) same += static_cast<int>(r.columns[c].cls) == truth_cls[c];
      std::printf("  %-24s %8.0f %%\n", "grey-level blocks", 100.0 * same / static_cast<double>(p1.size()));
      // Margins: the deciding measures (image, then particles) over the columns of
      // each raw particle class, as ranges [min, max].
      for (const char* who : {"/symmetry", "/symmetry/particles"}) {
        const std::string w = who;
        const auto s1 = h5.read<float>(w + "/similarity_1"), s2 = h5.read<float>(w + "/similarity_2");
        const auto phh = h5.read<float>(w + "/power_half");
        const auto raw = h5.read<std::int8_t>("/symmetry/particles/raw_class");
        for (int k = 2; k <= 4; ++k) {
          double lo1 = 9, hi1 = -9, lo2 = 9, hi2 = -9, log = 9, hig = -9, loh = 9, hih = -9;
          int cnt = 0;
          for (std::size_t c = 0; c < s1.size(); ++c) {
            if (raw[c] != k) continue;
            ++cnt;
            lo1 = std::min(lo1, double(s1[c])), hi1 = std::max(hi1, double(s1[c]));
            lo2 = std::min(lo2, double(s2[c])), hi2 = std::max(hi2, double(s2[c]));
            log = std::min(log, double(s2[c] - s1[c])), hig = std::max(hig, double(s2[c] - s1[c]));
            loh = std::min(loh, double(phh[c])), hih = std::max(hih, double(phh[c]));
          }
          if (cnt)
            std::printf("  %-10s on %3d raw-%-12s columns: S1 [%5.2f, %5.2f]  S2 [%5.2f, %5.2f]  S2-S1 [%5.2f, %5.2f]  "
                        "f/2 [%4.2f, %4.2f]\n",
                        w == "/symmetry" ? "image" : "particles", cnt,
                        sv::to_string(static_cast<sv::TemporalClass>(k)), lo1, hi1, lo2, hi2, log, hig, loh, hih);
        }
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "symmetry_signals: %s\n", e.what());
    return 1;
  }
  return 0;
}
