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
  try {
    if (!h5.file().nameExists("/piv")) h5.file().createGroup("/piv");
  } catch (const H5::Exception& e) {
    throw Error("cannot create group /piv in '" + h5.path() + "': " + e.getDetailMsg());
  }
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

void write_field(vision::H5Writer& h5, const VectorField& f) {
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

}  // namespace shakelab::piv
