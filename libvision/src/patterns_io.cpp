#include "shakelab/vision/patterns_io.hpp"

#include "shakelab/vision/error.hpp"

namespace shakelab::vision {

void write_patterns(H5Writer& h5, const PatternResult& r, const ColumnProfiles& prof, const PatternOptions& o,
                    const std::string& summary) {
  const std::string g = "/patterns";
  for (const char* grp : {"/patterns", "/patterns/segments", "/patterns/rolls"}) h5.create_group(grp);
  const double d = o.diameter_px;
  auto unit = [](const char* u, const char* def = "") {
    Attrs a{{"units", std::string(u)}};
    if (*def) a.push_back({"definition", std::string(def)});
    return a;
  };
  const std::string codes = pattern_codes();
  const std::size_t nc = r.columns.size();
  std::vector<float> x(nc), xd(nc), conf(nc), peak(nc), peak_h(nc), inv(nc), flt(nc), dfr(nc), sd(nc), amp(nc);
  std::vector<std::int32_t> b(nc), e(nc);
  std::vector<std::int8_t> lab(nc), raw(nc), tc(nc);
  for (std::size_t i = 0; i < nc; ++i) {
    const auto& c = r.columns[i];
    x[i] = 0.5f * static_cast<float>(c.begin_px + c.end_px);
    xd[i] = static_cast<float>(x[i] / d);
    b[i] = c.begin_px;
    e[i] = c.end_px;
    lab[i] = static_cast<std::int8_t>(c.label);
    raw[i] = static_cast<std::int8_t>(c.raw_label);
    tc[i] = static_cast<std::int8_t>(c.temporal);
    conf[i] = static_cast<float>(c.confidence);
    peak[i] = static_cast<float>(c.peak_fraction);
    peak_h[i] = static_cast<float>(c.peak_height_px);
    inv[i] = static_cast<float>(c.inversion);
    flt[i] = static_cast<float>(c.floating);
    dfr[i] = static_cast<float>(c.dense_frames);
    sd[i] = static_cast<float>(c.com_sd_px);
    amp[i] = static_cast<float>(c.wave_amplitude_px);
  }
  h5.write(g + "/x_px", x, unit("px", "column centre, x right"));
  h5.write(g + "/x_d", xd, unit("particle diameters"));
  h5.write(g + "/column_begin_px", b, unit("px"));
  h5.write(g + "/column_end_px", e, unit("px", "one past the last pixel column"));
  h5.write(g + "/label", lab, {{"units", std::string("code")}, {"codes", codes},
                               {"definition", std::string("label after absorbing short runs")}});
  h5.write(g + "/raw_label", raw, {{"units", std::string("code")}, {"codes", codes}});
  h5.write(g + "/temporal_class", tc,
           {{"units", std::string("code")},
            {"codes", std::string("0 undetermined, 1 static, 2 period-1, 3 period-2, 4 asynchronous")}});
  h5.write(g + "/confidence", conf, unit("0..1", "smallest normalised margin of the deciding rules"));
  h5.write(g + "/peak_fraction", peak, unit("solid fraction", "maximum of the time-mean container-frame profile"));
  h5.write(g + "/peak_height_px", peak_h, unit("px", "height of that maximum above the base"));
  h5.write(g + "/inversion", inv,
           unit("1", prof.line_density.empty()
                         ? "1 - (minimum of the profile between 0.5 d and the peak) / peak"
                         : "1 - (minimum of the line-density profile between 0.5 d and its peak) / peak"));
  h5.write(g + "/floating", flt, unit("fraction of frames", "dense layer's bottom at least min_gap_d above the base"));
  h5.write(g + "/dense_frames", dfr, unit("fraction of frames", "frames in which the column had a dense layer"));
  h5.write(g + "/com_sd_px", sd, unit("px", "s.d. over time of the solid centre of mass above the base"));
  h5.write(g + "/wave_amplitude_px", amp, unit("px", "signed f/2 amplitude of the surface height (period-2 segments: UW, and BB relabelled for want of a node; 0 elsewhere)"));
  std::string why;
  for (std::size_t i = 0; i < nc; ++i) why += (i ? "\n" : "") + r.columns[i].reason;
  h5.write_string(g + "/column_reason", why, unit("text", "one line per column: why undetermined (empty if not)"));
  // Profiles.
  if (prof.columns > 0 && prof.bins > 0) {
    std::vector<float> fr(prof.fraction.begin(), prof.fraction.end());
    h5.write(g + "/profile", fr.data(), {static_cast<hsize_t>(prof.columns), static_cast<hsize_t>(prof.bins)},
             {{"units", std::string("solid fraction")}, {"axes", std::string("column, height bin (0 at the base)")},
              {"bin_px", prof.bin_px}});
    if (!prof.line_density.empty()) {
      std::vector<float> ld(prof.line_density.begin(), prof.line_density.end());
      h5.write(g + "/line_density_profile", ld.data(),
               {static_cast<hsize_t>(prof.columns), static_cast<hsize_t>(prof.bins)},
               {{"units", std::string("grain cross-sections per line of sight")},
                {"definition", std::string("time mean of -ln(1 - c) per bin (c: covered fraction, capped half a "
                                           "pixel below full): the depth-aware Leidenfrost measures use it")},
                {"axes", std::string("column, height bin (0 at the base)")},
                {"bin_px", prof.bin_px}});
    }
    if (!prof.phase_peak_line_density.empty()) {
      std::vector<float> pp(prof.phase_peak_line_density.begin(), prof.phase_peak_line_density.end());
      const std::string def = "-ln(1 - c) of the coverage averaged in " + std::to_string(kProfilePhaseBins) +
                              " drive-phase bins over two periods: its densest 1 d window, averaged over the phase "
                              "bins (the density of the column's densest layer where it is at each phase)";
      h5.write(g + "/phase_peak_line_density", pp,
               {{"units", std::string("grain cross-sections per line of sight")}, {"definition", def}});
    }
  }
  // Segments.
  const std::size_t ns = r.segments.size();
  std::vector<std::int8_t> sl(ns);
  std::vector<std::int32_t> sb(ns), se(ns), sn(ns);
  std::vector<float> sbd(ns), sed(ns), sfrac(ns), swl(ns);
  for (std::size_t i = 0; i < ns; ++i) {
    const auto& s = r.segments[i];
    sl[i] = static_cast<std::int8_t>(s.label);
    sb[i] = s.begin_px;
    se[i] = s.end_px;
    sn[i] = s.nodes;
    sbd[i] = static_cast<float>(s.begin_px / d);
    sed[i] = static_cast<float>(s.end_px / d);
    sfrac[i] = static_cast<float>((s.end_px - s.begin_px) / std::max(1.0, r.width_px));
    swl[i] = static_cast<float>(s.wavelength_px);
  }
  h5.write(g + "/segments/label", sl, {{"units", std::string("code")}, {"codes", codes}});
  h5.write(g + "/segments/begin_px", sb, unit("px"));
  h5.write(g + "/segments/end_px", se, unit("px", "exclusive"));
  h5.write(g + "/segments/begin_d", sbd, unit("particle diameters"));
  h5.write(g + "/segments/end_d", sed, unit("particle diameters"));
  h5.write(g + "/segments/fraction", sfrac, unit("fraction of the cell width"));
  h5.write(g + "/segments/nodes", sn, unit("count", "UW: nodes of the standing wave"));
  h5.write(g + "/segments/wavelength_px", swl, unit("px", "UW: twice the mean node spacing (0: fewer than 2 nodes)"));
  // Rolls.
  const std::size_t nr = r.rolls.rolls.size();
  std::vector<float> rx(nr), rz(nr), rb(nr), re(nr), rw(nr), rs(nr);
  std::vector<std::int8_t> rsense(nr);
  for (std::size_t i = 0; i < nr; ++i) {
    const auto& k = r.rolls.rolls[i];
    rx[i] = static_cast<float>(k.x_px);
    rz[i] = static_cast<float>(k.z_px);
    rb[i] = static_cast<float>(k.begin_px);
    re[i] = static_cast<float>(k.end_px);
    rw[i] = static_cast<float>(k.vorticity_hz);
    rs[i] = static_cast<float>(k.strength_px2_s);
    rsense[i] = k.counter_clockwise() ? 1 : -1;
  }
  h5.write(g + "/rolls/x_px", rx, unit("px", "roll centre along x"));
  h5.write(g + "/rolls/z_px", rz, unit("px", "roll centre height above the base's rest position (z up)"));
  h5.write(g + "/rolls/begin_px", rb, unit("px"));
  h5.write(g + "/rolls/end_px", re, unit("px"));
  {
    const std::vector<float> cx(r.rolls.column_x_px.begin(), r.rolls.column_x_px.end()),
        cs(r.rolls.column_speed_px_s.begin(), r.rolls.column_speed_px_s.end());
    h5.write(g + "/rolls/column_x_px", cx, unit("px", "columns of the velocity field's grid"));
    h5.write(g + "/rolls/column_speed_px_s", cs,
             unit("px/s", "rms speed of the mean flow over each grid column's valid cells (a floating layer is "
                          "convection where it is at least roll_fraction x the fastest column's)"));
  }
  h5.write(g + "/rolls/vorticity_hz", rw, unit("1/s", "column-mean vorticity at the centre, > 0 counter-clockwise (x right, z up)"));
  h5.write(g + "/rolls/strength_px2_s", rs, unit("px^2/s", "circulation over the roll's extent"));
  h5.write(g + "/rolls/sense", rsense, unit("code", "+1 counter-clockwise, -1 clockwise (as seen by the camera)"));
  h5.set_attrs(g + "/rolls", {{"given", std::int64_t{r.rolls.given}},
                              {"determined", std::int64_t{r.rolls.determined}},
                              {"reason", r.rolls.reason},
                              {"divergence_ratio", r.rolls.divergence_ratio},
                              {"rms_speed_px_s", r.rolls.rms_speed_px_s},
                              {"significant_vorticity_hz", r.rolls.significant_hz}});
  h5.write_string(g + "/name", r.name);
  h5.write_string(g + "/summary", summary);
  std::string reasons;
  for (const auto& s : r.reasons) reasons += (reasons.empty() ? "" : "\n") + s;
  h5.write_string(g + "/reasons", reasons);
  h5.set_attrs(g, {{"determined", std::int64_t{r.determined}},
                   {"particle_diameter_px", d},
                   {"frames", std::int64_t{prof.frames}},
                   {"frames_with_base", std::int64_t{prof.frames_with_base}},
                   {"min_periods", o.min_periods},
                   {"min_frames_per_period", o.min_frames_per_period},
                   {"min_base_fraction", o.min_base_fraction},
                   {"dense_fraction", o.dense_fraction},
                   {"inversion_depth", o.inversion_depth},
                   {"floating_fraction", o.floating_fraction},
                   {"solid_motion_d", o.solid_motion_d},
                   {"min_flow_d_per_period", o.min_flow_d_per_period},
                   {"max_divergence_ratio", o.max_divergence_ratio},
                   {"roll_fraction", o.roll_fraction},
                   {"min_segment_columns", std::int64_t{o.min_segment_columns}}});
}

}  // namespace shakelab::vision
