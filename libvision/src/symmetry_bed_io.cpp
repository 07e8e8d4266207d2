#include "shakelab/vision/symmetry_bed_io.hpp"

namespace shakelab::vision {

void write_bed_measures(H5Writer& h5, const std::string& g, const SymmetryResult& r, const ColumnSignals& sig,
                        const SymmetryOptions& o, bool base_given) {
  base_given = base_given && r.container_frame;
  const std::size_t nc = r.columns.size();
  std::vector<float> ps1(nc), ps2(nc), mot(nc);
  for (std::size_t i = 0; i < nc; ++i) {
    ps1[i] = static_cast<float>(r.columns[i].pixel_similarity_1);
    ps2[i] = static_cast<float>(r.columns[i].pixel_similarity_2);
    mot[i] = static_cast<float>(r.columns[i].bed_motion_px);
  }
  auto frac = [](const char* def) {
    return Attrs{{"units", std::string("fraction (dimensionless)")}, {"definition", std::string(def)}};
  };
  h5.write(g + "/pixel_similarity_1", ps1,
           frac("S(tau) of the column's grey-level blocks (the block vector p), kept beside the deciding bed S"));
  h5.write(g + "/pixel_similarity_2", ps2, frac("S(2 tau) of the column's grey-level blocks"));
  h5.write(g + "/bed_motion_px", mot, {{"units", std::string("px")},
                                       {"definition", std::string("sqrt(lag-1-frame autocovariance) of the bed "
                                                                  "centre-of-mass height")}});
  const hsize_t nf = static_cast<hsize_t>(sig.frames), ncol = static_cast<hsize_t>(sig.columns);
  if (nf > 0 && sig.bed_com_px.size() == nf * ncol) {
    const std::string frame = base_given ? "above the base (box frame)" : "above the region bottom";
    auto with = [&](const char* units, const std::string& def) {
      return Attrs{{"axes", std::string("frame, column")}, {"units", std::string(units)}, {"definition", def}};
    };
    h5.write(g + "/signals/bed_surface_height_px", sig.bed_surface_px.data(), {nf, ncol},
             with("px", "dense-bed surface: from the base up, where the column window's solid fraction (smoothed "
                        "over a grain) first drops below dense_fraction x its maximum; " + frame));
    h5.write(g + "/signals/bed_com_height_px", sig.bed_com_px.data(), {nf, ncol},
             with("px", "centre of mass of the solid pixels below the dense-bed surface + half a grain; " + frame));
    h5.write(g + "/signals/bed_fill", sig.bed_fill.data(), {nf, ncol},
             with("fraction (0..1)", "largest smoothed solid fraction of the column window"));
  }
  h5.set_attrs(g, {{"grain_px", o.grain_px > 0 ? o.grain_px : static_cast<double>(o.column_px)},
                   {"bed_window_px", o.bed_window_px},
                   {"dense_fraction", o.dense_fraction},
                   {"bed_weight", std::string(o.bed_line_density ? "line" : "coverage")},
                   {"two_sided", std::int64_t{o.two_sided ? 1 : 0}},
                   {"static_bed_grains", o.static_bed_grains},
                   {"base_frame", std::string(base_given ? "box" : "region bottom")},
                   {"deciding_signal", std::string(r.container_frame ? "bed_com_height_px" : "grey-level blocks")}});
}

}  // namespace shakelab::vision
