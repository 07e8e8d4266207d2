#include "shakelab/piv/field_io.hpp"

#include <cmath>
#include <fstream>

#include "shakelab/vision/error.hpp"
#include "shakelab/vision/output_file.hpp"

namespace shakelab::piv {

namespace {
const vision::Attrs kGridAxes{{"axes", std::string("y (row index, downward), x (column index, rightward)")}};
}

void write_grid(vision::H5Writer& h5, const VectorField& f) {
  h5.create_group("/piv");
  std::vector<float> x(f.size()), y(f.size());
  for (int iy = 0; iy < f.ny; ++iy)
    for (int ix = 0; ix < f.nx; ++ix) {
      x[f.at(ix, iy)] = static_cast<float>(f.x_px[ix]);
      y[f.at(ix, iy)] = static_cast<float>(f.y_px[iy]);
    }
  const std::vector<hsize_t> dims{static_cast<hsize_t>(f.ny), static_cast<hsize_t>(f.nx)};
  vision::Attrs ax = kGridAxes;
  ax.push_back({"units", std::string("px")});
  ax.push_back({"definition", std::string("window centre, px from the left image edge (pixel i covers [i, i+1)), x right")});
  h5.write("/piv/x", x.data(), dims, ax);
  ax.back() = {"definition", std::string("window centre, px from the top image edge, y down")};
  h5.write("/piv/y", y.data(), dims, ax);
}

void write_field(vision::H5Writer& h5, const VectorField& f, const vision::Attrs& attrs) {
  write_grid(h5, f);
  const std::vector<hsize_t> dims{1, static_cast<hsize_t>(f.ny), static_cast<hsize_t>(f.nx)};
  const std::string axes = "pair, y (row index, downward), x (column index, rightward)";
  h5.write("/piv/u", f.u.data(), dims, {{"units", std::string("px/frame")}, {"axes", axes},
                                        {"definition", std::string("displacement along x (right)")}});
  h5.write("/piv/v", f.v.data(), dims, {{"units", std::string("px/frame")}, {"axes", axes},
                                        {"definition", std::string("displacement along y (down)")}});
  std::vector<std::uint8_t> flag(f.size());
  for (std::size_t i = 0; i < f.size(); ++i) flag[i] = static_cast<std::uint8_t>(f.flag[i]);
  h5.write("/piv/flag", flag.data(), dims, {{"units", std::string("1")}, {"axes", axes},
                                            {"definition", std::string("0 valid, 1 replaced, 2 invalid, 3 masked")}});
  h5.write("/piv/peak_ratio", f.peak_ratio.data(), dims,
           {{"units", std::string("1")}, {"axes", axes}, {"definition", std::string("first / second correlation peak")}});
  if (!attrs.empty()) h5.set_attrs("/piv", attrs);
}

std::int64_t field_pairs(const std::string& path) {
  vision::H5Reader r(path);
  if (!r.exists("/piv/u")) throw Error("'" + path + "' is not a shakelab PIV file (no /piv/u)");
  const auto d = r.dims("/piv/u");
  if (d.size() != 3) throw Error("'" + path + "': /piv/u should have 3 dimensions [pairs, ny, nx]");
  return static_cast<std::int64_t>(d[0]);
}

VectorField read_field(const std::string& path, std::int64_t pair) {
  vision::H5Reader r(path);
  for (const char* name : {"/piv/x", "/piv/y", "/piv/u", "/piv/v"})
    if (!r.exists(name)) throw Error("'" + path + "' is not a shakelab PIV file (no " + std::string(name) + ")");
  std::vector<hsize_t> gd, ud;
  const auto x = r.read<float>("/piv/x", &gd);
  const auto y = r.read<float>("/piv/y");
  const auto u = r.read<float>("/piv/u", &ud);
  const auto v = r.read<float>("/piv/v");
  if (gd.size() != 2 || ud.size() != 3 || ud[1] != gd[0] || ud[2] != gd[1])
    throw Error("'" + path + "': /piv/u is not [pairs, ny, nx] over the /piv/x grid");
  if (pair < 0 || static_cast<hsize_t>(pair) >= ud[0])
    throw Error("'" + path + "' has " + std::to_string(ud[0]) + " pairs; pair " + std::to_string(pair) + " requested");
  VectorField f;
  f.resize(static_cast<int>(gd[1]), static_cast<int>(gd[0]));
  for (int ix = 0; ix < f.nx; ++ix) f.x_px.push_back(x[static_cast<std::size_t>(ix)]);
  for (int iy = 0; iy < f.ny; ++iy) f.y_px.push_back(y[static_cast<std::size_t>(iy) * f.nx]);
  const std::size_t off = static_cast<std::size_t>(pair) * f.size();
  std::copy(u.begin() + static_cast<std::ptrdiff_t>(off), u.begin() + static_cast<std::ptrdiff_t>(off + f.size()), f.u.begin());
  std::copy(v.begin() + static_cast<std::ptrdiff_t>(off), v.begin() + static_cast<std::ptrdiff_t>(off + f.size()), f.v.begin());
  if (r.exists("/piv/flag")) {
    const auto fl = r.read<std::uint8_t>("/piv/flag");
    for (std::size_t i = 0; i < f.size(); ++i) f.flag[i] = static_cast<Flag>(std::min<int>(fl[off + i], 3));
  }
  if (r.exists("/piv/peak_ratio")) {
    const auto pr = r.read<float>("/piv/peak_ratio");
    std::copy(pr.begin() + static_cast<std::ptrdiff_t>(off), pr.begin() + static_cast<std::ptrdiff_t>(off + f.size()),
              f.peak_ratio.begin());
  }
  if (f.nx > 1) f.step_px = static_cast<int>(std::lround(f.x_px[1] - f.x_px[0]));
  if (r.has_attr("/piv", "window_px")) f.window_px = static_cast<int>(r.attr_int("/piv", "window_px"));
  return f;
}

void write_csv(const std::string& path, const VectorField& f, const std::string& header_comment) {
  vision::OutputFile out(path);
  {
    std::ofstream s(out.temp_path());
    if (!s) throw Error("cannot create '" + path + "'");
    s << "# " << header_comment << "\n";
    s << "# x_px, y_px: window centre (x right, y down); u_px, v_px: px/frame; flag: 0 valid, 1 replaced, "
         "2 invalid, 3 masked\n";
    s << "x_px,y_px,u_px,v_px,flag\n";
    for (int iy = 0; iy < f.ny; ++iy)
      for (int ix = 0; ix < f.nx; ++ix) {
        const std::size_t i = f.at(ix, iy);
        s << f.x_px[ix] << ',' << f.y_px[iy] << ',' << f.u[i] << ',' << f.v[i] << ','
          << static_cast<int>(f.flag[i]) << '\n';
      }
    if (!s) throw Error("cannot write '" + path + "'");
  }
  out.commit();
}

// ---------------------------------------------------------------- mean field

void FieldMean::add(const VectorField& f) {
  if (pairs_ == 0 || f.size() != sum_u_.size()) {
    sum_u_.assign(f.size(), 0.0);
    sum_v_.assign(f.size(), 0.0);
    count_.assign(f.size(), 0);
  }
  for (std::size_t i = 0; i < f.size(); ++i)
    if (f.flag[i] == Flag::kValid || f.flag[i] == Flag::kReplaced) {
      sum_u_[i] += f.u[i];
      sum_v_[i] += f.v[i];
      ++count_[i];
    }
  last_ = f;
  ++pairs_;
}

VectorField FieldMean::mean() const {
  SHAKELAB_ASSERT(pairs_ > 0);
  VectorField m = last_;
  for (std::size_t i = 0; i < m.size(); ++i) {
    if (m.flag[i] == Flag::kMasked) continue;
    m.flag[i] = count_[i] ? Flag::kValid : Flag::kInvalid;
    m.u[i] = count_[i] ? static_cast<float>(sum_u_[i] / static_cast<double>(count_[i])) : 0.0f;
    m.v[i] = count_[i] ? static_cast<float>(sum_v_[i] / static_cast<double>(count_[i])) : 0.0f;
  }
  return m;
}

// ---------------------------------------------------------------- streaming writer

const char* to_string(DerivedQuantity q) {
  switch (q) {
    case DerivedQuantity::kVorticity: return "vorticity";
    case DerivedQuantity::kDivergence: return "divergence";
    case DerivedQuantity::kSpeed: return "speed";
  }
  return "?";
}

struct PivFileWriter::Appenders {
  using F = vision::H5Appender<float>;
  std::unique_ptr<F> u, v, pr, um, vm, ud, vd;
  std::unique_ptr<vision::H5Appender<std::uint8_t>> flag;
  std::vector<std::unique_ptr<F>> derived;
  // Streamed too (issue 15): after kill -9 the partial says which frames each pair is.
  std::unique_ptr<vision::H5Appender<std::int64_t>> frame_a, frame_b;
};

PivFileWriter::PivFileWriter(vision::H5Writer& h5, const PivUnits& units, std::vector<DerivedQuantity> derived)
    : h5_(h5), units_(units), derived_(std::move(derived)) {}

PivFileWriter::~PivFileWriter() = default;

void PivFileWriter::append(const VectorField& f, std::int64_t frame_a, std::int64_t frame_b) {
  const std::size_t n = f.size();
  if (!app_) {
    write_grid(h5_, f);
    app_ = std::make_unique<Appenders>();
    auto& a = *app_;
    const std::vector<hsize_t> rec{static_cast<hsize_t>(f.ny), static_cast<hsize_t>(f.nx)};
    const std::string axes = "pair, y (row index, downward), x (column index, rightward)";
    const auto at = [&](const std::string& units, const std::string& def) {
      return vision::Attrs{{"units", units}, {"axes", axes}, {"definition", def}};
    };
    using F = vision::H5Appender<float>;
    a.u = std::make_unique<F>(h5_, "/piv/u", rec,
                              at("px/frame", "displacement along x (right) per recording frame: pair displacement / "
                                             "(frame_b - frame_a)"));
    a.v = std::make_unique<F>(h5_, "/piv/v", rec, at("px/frame", "displacement along y (down) per recording frame"));
    a.flag = std::make_unique<vision::H5Appender<std::uint8_t>>(h5_, "/piv/flag", rec,
                                                                at("1", "0 valid, 1 replaced, 2 invalid, 3 masked"));
    a.pr = std::make_unique<F>(h5_, "/piv/peak_ratio", rec, at("1", "first / second correlation peak"));
    if (units_.metric()) {
      a.um = std::make_unique<F>(h5_, "/piv/u_m_per_s", rec, at("m/s", "u x m_per_px x fps"));
      a.vm = std::make_unique<F>(h5_, "/piv/v_m_per_s", rec, at("m/s", "v x m_per_px x fps (down)"));
    }
    if (units_.d_per_tau()) {
      a.ud = std::make_unique<F>(h5_, "/piv/u_d_per_tau", rec,
                                 at("d/tau", "u fps / (d_px shake_hz): diameters per drive period"));
      a.vd = std::make_unique<F>(h5_, "/piv/v_d_per_tau", rec, at("d/tau", "as u_d_per_tau, down"));
    }
    const vision::Attrs frame_units{{"units", std::string("frame number in source")}};
    a.frame_a = std::make_unique<vision::H5Appender<std::int64_t>>(h5_, "/piv/frame_a", std::vector<hsize_t>{},
                                                                   frame_units, 16, std::int64_t{-1});
    a.frame_b = std::make_unique<vision::H5Appender<std::int64_t>>(h5_, "/piv/frame_b", std::vector<hsize_t>{},
                                                                   frame_units, 16, std::int64_t{-1});
    for (const auto d : derived_) {
      if (d == DerivedQuantity::kVorticity)
        a.derived.push_back(std::make_unique<F>(h5_, "/piv/vorticity", rec,
                                                at("1/frame", "dv/dx - du/dy (image axes; > 0 clockwise on screen)")));
      else if (d == DerivedQuantity::kDivergence)
        a.derived.push_back(std::make_unique<F>(h5_, "/piv/divergence", rec, at("1/frame", "du/dx + dv/dy")));
      else
        a.derived.push_back(std::make_unique<F>(h5_, "/piv/speed", rec, at("px/frame", "sqrt(u^2 + v^2)")));
    }
  }
  auto& a = *app_;
  a.u->append(f.u.data());
  a.v->append(f.v.data());
  std::vector<std::uint8_t> fl(n);
  for (std::size_t i = 0; i < n; ++i) fl[i] = static_cast<std::uint8_t>(f.flag[i]);
  a.flag->append(fl.data());
  a.pr->append(f.peak_ratio.data());
  std::vector<float> tmp(n);
  const auto scaled = [&](const std::vector<float>& c, double k) {
    for (std::size_t i = 0; i < n; ++i) tmp[i] = static_cast<float>(c[i] * k);
    return tmp.data();
  };
  if (a.um) {
    const double k = units_.m_per_px * units_.fps;
    a.um->append(scaled(f.u, k));
    a.vm->append(scaled(f.v, k));
  }
  if (a.ud) {
    const double k = units_.fps / (units_.particle_diameter_px * units_.shake_hz);
    a.ud->append(scaled(f.u, k));
    a.vd->append(scaled(f.v, k));
  }
  for (std::size_t d = 0; d < derived_.size(); ++d) {
    const auto q = derived_[d] == DerivedQuantity::kVorticity    ? vorticity(f)
                   : derived_[d] == DerivedQuantity::kDivergence ? divergence(f)
                                                                 : speed(f);
    a.derived[d]->append(q.data());
  }
  a.frame_a->append(&frame_a);
  a.frame_b->append(&frame_b);
  h5_.flush_if_due();  // after the whole pair: a flush never splits one
  mean_.add(f);
  frame_a_.push_back(frame_a);
  frame_b_.push_back(frame_b);
}

void PivFileWriter::close_appenders() {
  if (!app_) return;
  auto& a = *app_;
  for (auto* f : {a.u.get(), a.v.get(), a.pr.get(), a.um.get(), a.vm.get(), a.ud.get(), a.vd.get()})
    if (f) f->close();
  for (auto& f : a.derived) f->close();
  a.flag->close();
  a.frame_a->close();
  a.frame_b->close();
}

void PivFileWriter::set_attributes(const vision::Attrs& attrs) {
  h5_.create_group("/piv");
  h5_.set_attrs("/piv", attrs);
}

void PivFileWriter::finish() {
  SHAKELAB_ASSERT(pairs() > 0);
  close_appenders();
  const VectorField& like = mean_.last();
  const std::vector<hsize_t> dims{static_cast<hsize_t>(like.ny), static_cast<hsize_t>(like.nx)};
  const auto m = mean_.mean();
  vision::Attrs a = kGridAxes;
  a.push_back({"units", std::string("px/frame")});
  a.push_back({"definition", std::string("mean over pairs of valid and replaced vectors")});
  h5_.write("/piv/mean_u", m.u.data(), dims, a);
  h5_.write("/piv/mean_v", m.v.data(), dims, a);
  std::vector<std::int32_t> c(mean_.count().begin(), mean_.count().end());
  vision::Attrs ac = kGridAxes;
  ac.push_back({"units", std::string("pairs")});
  h5_.write("/piv/mean_count", c.data(), dims, ac);
  // /piv/frame_a and /piv/frame_b were streamed by append().
  if (units_.fps > 0) {
    std::vector<double> t;
    for (std::size_t k = 0; k < frame_a_.size(); ++k)
      t.push_back(0.5 * static_cast<double>(frame_a_[k] + frame_b_[k]) / units_.fps);
    h5_.write("/piv/time_s", t, {{"units", std::string("s")}, {"definition", std::string("mid-time of the pair")}});
  }
}

vision::Attrs piv_attributes(const PivOptions& p, const PivRunInfo& run, const PivUnits& units) {
  std::vector<double> win(p.windows_px.begin(), p.windows_px.end());
  vision::Attrs a{{"windows_px", win},
                  {"window_px", std::int64_t{p.windows_px.back()}},
                  {"step_px", std::int64_t{p.step_px(static_cast<int>(p.windows_px.size()) - 1)}},
                  {"overlap", p.overlap},
                  {"deform", std::int64_t{p.deform ? 1 : 0}},
                  {"interpolation", std::string(to_string(p.interpolation))},
                  {"final_iterations", std::int64_t{p.final_iterations}},
                  {"iteration_tolerance_px", p.iteration_tolerance_px},
                  {"residual_tolerance_px", p.residual_tolerance_px},
                  {"subpixel", std::string(to_string(p.subpixel))},
                  {"median_test", std::int64_t{p.validation.median_test ? 1 : 0}},
                  {"median_eps_px", p.validation.median_eps_px},
                  {"median_threshold", p.validation.median_threshold},
                  {"min_peak_ratio", p.validation.min_peak_ratio},
                  {"min_correlation", p.validation.min_correlation},
                  {"max_displacement_px", p.validation.max_displacement_px},
                  {"median_iterative", std::int64_t{p.validation.median_iterative ? 1 : 0}},
                  {"cluster_radius", std::int64_t{p.validation.cluster_radius}},
                  {"cluster_threshold", p.validation.cluster_threshold},
                  {"match_margin", p.validation.match_margin},
                  {"min_texture", p.min_texture},
                  {"mask", run.mask},
                  {"pair_gap", run.pair_gap},
                  {"mode", std::string(run.ensemble ? "ensemble (summed correlation)" : "pairs")},
                  {"axes", std::string("x right, y down (image axes); u, v in px/frame, positive right / down")},
                  {"fps", units.fps}};
  if (units.metric()) a.push_back({"m_per_px", units.m_per_px});
  if (units.d_per_tau()) {
    a.push_back({"particle_diameter_px", units.particle_diameter_px});
    a.push_back({"shake_hz", units.shake_hz});
  }
  return a;
}

VectorField read_mean_field(const std::string& path) {
  vision::H5Reader r(path);
  for (const char* name : {"/piv/x", "/piv/y", "/piv/mean_u", "/piv/mean_v", "/piv/mean_count"})
    if (!r.exists(name)) throw Error("'" + path + "' has no " + name + " (not a PIV file of a movie)");
  std::vector<hsize_t> dims;
  const auto x = r.read<float>("/piv/x", &dims);
  if (dims.size() != 2) throw Error("'" + path + "': /piv/x should be [ny, nx]");
  const auto y = r.read<float>("/piv/y");
  VectorField f;
  f.resize(static_cast<int>(dims[1]), static_cast<int>(dims[0]));
  f.x_px.resize(static_cast<std::size_t>(f.nx));
  f.y_px.resize(static_cast<std::size_t>(f.ny));
  for (int ix = 0; ix < f.nx; ++ix) f.x_px[static_cast<std::size_t>(ix)] = x[f.at(ix, 0)];
  for (int iy = 0; iy < f.ny; ++iy) f.y_px[static_cast<std::size_t>(iy)] = y[f.at(0, iy)];
  f.u = r.read<float>("/piv/mean_u");
  f.v = r.read<float>("/piv/mean_v");
  const auto c = r.read<std::int32_t>("/piv/mean_count");
  if (f.u.size() != f.size() || f.v.size() != f.size() || c.size() != f.size())
    throw Error("'" + path + "': /piv/mean_u, mean_v, mean_count do not match the grid");
  for (std::size_t i = 0; i < f.size(); ++i) f.flag[i] = c[i] > 0 ? Flag::kValid : Flag::kInvalid;
  if (r.has_attr("/piv", "window_px")) f.window_px = static_cast<int>(r.attr_int("/piv", "window_px"));
  if (r.has_attr("/piv", "step_px")) f.step_px = static_cast<int>(r.attr_int("/piv", "step_px"));
  return f;
}

}  // namespace shakelab::piv
