// PIV (libpiv) of rendered consecutive frames (libsim renderer) against the known
// coarse-grained velocity of the simulated particles (issue 5, "identical analysis").
//
// The simulation files are manufactured (tests/sim/make_sim_file.hpp layout) so that
// the particle displacements between the two frames are known exactly:
//   * dense: a jittered triangular monolayer (one disk per site, touching) moving as a
//     rigid body (translation + rotation), the texture PIV is made for;
//   * gas-like: random disks at area fraction ~0.3 carried by a smooth flow plus a
//     small random (thermal) part;
//   * fast gas, Gamma = 50, frames 1 ms apart: random velocities of the order of the
//     base speed, the case where PIV is expected to fail; its error is measured.
//
// Truth per final PIV window: the mean displacement (px/frame, image axes: x right,
// y down = -z) of the particles whose centres lie in the window. The cell is 1.2 d
// deep, so every particle is in the front (visible) layer. Windows count when they
// lie entirely inside the filled region shrunk by one particle diameter (so no
// window sees the region's edge, where disks enter or leave) and hold at least one
// particle centre (gas: two); all non-masked vectors count, replaced ones included,
// so that rejected vectors do not hide errors. The base is held still (box_z = 0);
// base and walls are outside every counted window.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <random>

#include "make_sim_file.hpp"
#include "shakelab/piv/analysis.hpp"
#include "shakelab/sim/render.hpp"
#include "shakelab/vision/frame_source.hpp"
#include "test_support.hpp"

namespace shakelab::sim {
namespace {

using test::SimData;
using test::SimSpec;

// Particles at frame 0 and their displacement to frame 1 (metres, lab x and z).
struct Motion {
  std::vector<double> x, y, z, dx, dz;
  std::vector<std::uint8_t> species;
  // Filled region (lab metres): windows are counted inside it.
  double x_lo = 0, x_hi = 0, z_lo = 0, z_hi = 0;
  void add(double xi, double yi, double zi, std::uint8_t sp) {
    x.push_back(xi), y.push_back(yi), z.push_back(zi), species.push_back(sp);
  }
};

struct Accuracy {
  double rms_px = 0;        // RMS of |measured - truth| (vector error), px/frame
  double max_px = 0;        // largest vector error
  double truth_rms_px = 0;  // RMS of |truth|, for scale
  double valid_fraction = 0;  // of counted windows, flagged kValid
  int windows = 0;
};

SimSpec base_spec(double fps) {
  SimSpec s;
  s.length_d = 50, s.depth_d = 1.2, s.height_d = 30, s.fps = fps, s.frames = 2;
  return s;
}

RenderOptions render_options() {
  RenderOptions o;
  o.width_px = 516;  // 500 px across the 50 d cell: 10 px per diameter, as the default camera
  return o;
}

Accuracy measure(const std::string& name, const SimSpec& spec, const Motion& m, const piv::PivOptions& popt,
                 int min_particles) {
  const auto n = m.x.size();
  SimData data;
  data.species = m.species;
  data.time_s = {0.0, 1.0 / spec.fps};
  data.box_z_m = {0.0, 0.0};
  for (int f = 0; f < 2; ++f)
    for (std::size_t i = 0; i < n; ++i) {
      data.position_m.push_back(static_cast<float>(m.x[i] + f * m.dx[i]));
      data.position_m.push_back(static_cast<float>(m.y[i]));
      data.position_m.push_back(static_cast<float>(m.z[i] + f * m.dz[i]));
    }
  SimSpec s = spec;
  s.particles = static_cast<int>(n);
  const auto path = (test::scratch_dir() / (name + ".h5")).string();
  test::write_sim_file(path, s, data);

  SimRenderer r(path, render_options());
  const Camera& cam = r.camera();
  vision::Image<std::uint8_t> img;
  piv::FloatImage a, b;
  for (int f = 0; f < 2; ++f) {
    r.render(f, img);
    auto& out = f == 0 ? a : b;
    out.resize(img.width(), img.height());
    for (std::size_t k = 0; k < out.size(); ++k) out.data()[k] = img.data()[k] / 255.0f;
  }
  piv::PivAnalyzer analyzer(popt);
  const piv::VectorField field = analyzer.analyze(a, b);

  // Region in px (rows grow downward), shrunk by one diameter.
  const double d_px = cam.diameter_px;
  const double c_lo = cam.column(m.x_lo) + d_px, c_hi = cam.column(m.x_hi) - d_px;
  const double r_lo = cam.row(m.z_hi) + d_px, r_hi = cam.row(m.z_lo) - d_px;
  const double half = 0.5 * field.window_px;
  Accuracy acc;
  double se = 0, st = 0;
  int valid = 0;
  for (int iy = 0; iy < field.ny; ++iy)
    for (int ix = 0; ix < field.nx; ++ix) {
      const double xc = field.x_px[ix], yc = field.y_px[iy];
      if (xc - half < c_lo || xc + half > c_hi || yc - half < r_lo || yc + half > r_hi) continue;
      const auto k = field.at(ix, iy);
      if (field.flag[k] == piv::Flag::kMasked) continue;
      double tu = 0, tv = 0;
      int count = 0;
      for (std::size_t i = 0; i < n; ++i) {
        const double c = cam.column(m.x[i]), row = cam.row(m.z[i]);
        if (c < xc - half || c >= xc + half || row < yc - half || row >= yc + half) continue;
        tu += m.dx[i] * cam.px_per_m, tv += -m.dz[i] * cam.px_per_m, ++count;
      }
      if (count < min_particles) continue;
      tu /= count, tv /= count;
      const double e = std::hypot(field.u[k] - tu, field.v[k] - tv);
      se += e * e, st += tu * tu + tv * tv;
      acc.max_px = std::max(acc.max_px, e);
      valid += field.flag[k] == piv::Flag::kValid;
      ++acc.windows;
    }
  if (acc.windows > 0) {
    acc.rms_px = std::sqrt(se / acc.windows);
    acc.truth_rms_px = std::sqrt(st / acc.windows);
    acc.valid_fraction = static_cast<double>(valid) / acc.windows;
  }
  std::printf("[%s] %d windows of %d px: RMS error %.3f px/frame, max %.3f, |truth| RMS %.3f, valid %.0f %%\n",
              name.c_str(), acc.windows, field.window_px, acc.rms_px, acc.max_px, acc.truth_rms_px,
              100 * acc.valid_fraction);
  return acc;
}

// Random glass/steel species (half each), as in the experiments' mixtures.
std::uint8_t species(std::mt19937_64& rng) { return std::uniform_real_distribution<double>(0, 1)(rng) < 0.5; }

// Random disks in [x_lo, x_hi] x [z_lo, z_hi] at area fraction `phi` (overlaps
// allowed: a 1.2 d deep cell lets projected disks overlap), y random across the depth.
Motion random_gas(const SimSpec& s, double phi, std::uint64_t seed) {
  Motion m;
  const double d = s.diameter_m;
  m.x_lo = 2 * d, m.x_hi = (s.length_d - 2) * d, m.z_lo = 2 * d, m.z_hi = (s.height_d - 4) * d;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(m.x_lo, m.x_hi), uz(m.z_lo, m.z_hi), uy(0.5 * d, (s.depth_d - 0.5) * d);
  const auto n = static_cast<int>(phi * (m.x_hi - m.x_lo) * (m.z_hi - m.z_lo) / (std::numbers::pi / 4 * d * d));
  for (int i = 0; i < n; ++i) m.add(ux(rng), uy(rng), uz(rng), species(rng));
  return m;
}

// The dense state's tolerance. On dense textures deformation PIV reaches a few
// hundredths to a tenth of a px (docs/piv.md; here the disks are 10 px wide, with
// sharp edges, random grey levels and 2 grey levels of noise); the truth is the mean
// of the 1-3 centres in a 16 px window, which differs from the rigid field at the
// window centre by up to omega x 8 px = 0.06 px. Measured 0.032-0.034 px RMS, at most
// 0.12 px in one window (seeds 1-6); 0.1 px RMS and 0.3 px per window leave ~3x margin.
constexpr double kDenseRmsPx = 0.1;
constexpr double kDenseMaxPx = 0.3;
// The gas-like state's tolerance: the random part (0.3 px/frame s.d. per component)
// does not average out over the 2-6 disks of a 32 px window, and PIV weights the
// disks by their contrast (steel and glass differ from the background by 55 and 130
// grey levels) rather than equally, so the window's pattern displacement differs from
// the plain mean of centres by a fraction of 0.3 px; a few disks cut by the window
// edge add to that. Measured 0.19-0.22 px RMS (seeds 1-6); 0.3 px RMS is the
// thermal s.d., well below the flow (~1.7 px RMS).
constexpr double kGasRmsPx = 0.3;

TEST(PivOnRenderedFrames, DenseRigidBedToATenthOfAPixel) {
  SimSpec s = base_spec(1000);
  const double d = s.diameter_m;
  Motion m;
  m.x_lo = 2 * d, m.x_hi = (s.length_d - 2) * d, m.z_lo = 1 * d, m.z_hi = 21 * d;
  std::mt19937_64 rng(test::test_seed(1));
  std::normal_distribution<double> jitter(0.0, 0.03 * d);
  const double dz_row = std::sqrt(3.0) / 2 * d;
  for (int j = 0; m.z_lo + 0.5 * d + j * dz_row < m.z_hi; ++j)
    for (int i = 0; m.x_lo + 0.5 * d + (i + 0.5 * (j % 2)) * d < m.x_hi; ++i)
      m.add(m.x_lo + 0.5 * d + (i + 0.5 * (j % 2)) * d + jitter(rng), 0.6 * d,
            m.z_lo + 0.5 * d + j * dz_row + jitter(rng), species(rng));
  // Rigid motion per frame: translation (1.3, 0.7) px, rotation 0.008 rad about the
  // bed's centre (up to ~2 px at the corners). 10 px per diameter: 1 px = d / 10.
  const double px = d / 10, omega = 0.008, xc = 0.5 * (m.x_lo + m.x_hi), zc = 0.5 * (m.z_lo + m.z_hi);
  for (std::size_t i = 0; i < m.x.size(); ++i) {
    const double rx = m.x[i] - xc, rz = m.z[i] - zc;
    m.dx.push_back(1.3 * px + (std::cos(omega) - 1) * rx - std::sin(omega) * rz);
    m.dz.push_back(0.7 * px + std::sin(omega) * rx + (std::cos(omega) - 1) * rz);
  }
  piv::PivOptions popt;  // defaults: 64, 32, 16 px windows, deformation
  const auto acc = measure("dense", s, m, popt, 1);
  ASSERT_GT(acc.windows, 100);
  EXPECT_LT(acc.rms_px, kDenseRmsPx);
  EXPECT_LT(acc.max_px, kDenseMaxPx);
  EXPECT_GT(acc.valid_fraction, 0.95);
}

TEST(PivOnRenderedFrames, GasLikeFlowToAThirdOfAPixel) {
  SimSpec s = base_spec(1000);
  Motion m = random_gas(s, 0.3, test::test_seed(1) + 1);
  // Smooth flow (px/frame): u = 1.5 + 0.8 sin(2 pi z / 20 d), v = -1.0 cos(2 pi x / 25 d),
  // plus a random part of 0.3 px/frame s.d. per component.
  const double d = s.diameter_m, px = d / 10;
  std::mt19937_64 rng(test::test_seed(1) + 2);
  std::normal_distribution<double> thermal(0.0, 0.3 * px);
  for (std::size_t i = 0; i < m.x.size(); ++i) {
    const double u = 1.5 + 0.8 * std::sin(2 * std::numbers::pi * m.z[i] / (20 * d));
    const double v = -1.0 * std::cos(2 * std::numbers::pi * m.x[i] / (25 * d));
    m.dx.push_back(u * px + thermal(rng));
    m.dz.push_back(-v * px + thermal(rng));  // image v is down, lab z up
  }
  piv::PivOptions popt;
  popt.windows_px = {64, 32};  // 32 px = 3.2 d: a few disks per window at this dilution
  const auto acc = measure("gas-like", s, m, popt, 2);
  ASSERT_GT(acc.windows, 50);
  EXPECT_LT(acc.rms_px, kGasRmsPx);
}

// Where PIV fails: a dilute gas at Gamma = 50 (f = 30 Hz, base speed
// Gamma g / (2 pi f) = 2.6 m/s) filmed at 1000 frames/s. Grains leave the vibrating
// base with speeds of the order of the base speed; here each velocity component is
// Gaussian with s.d. 0.5 x 2.6 = 1.3 m/s and no mean flow, i.e. 13 px/frame s.d. at
// 10 px per diameter: grains jump more than a diameter between frames in random
// directions, so consecutive images share no pattern to correlate. The test measures
// the error and asserts that it is large (several px/frame, many times the gas-like
// tolerance), documenting the breakdown instead of hiding it.
TEST(PivOnRenderedFrames, FastGasAtGamma50Between1msFramesFails) {
  SimSpec s = base_spec(1000);
  s.shake_hz = 30, s.gamma = 50;
  const double base_speed = s.gamma * 9.81 / (2 * std::numbers::pi * s.shake_hz);
  Motion m = random_gas(s, 0.15, test::test_seed(1) + 3);
  std::mt19937_64 rng(test::test_seed(1) + 4);
  std::normal_distribution<double> vel(0.0, 0.5 * base_speed);
  for (std::size_t i = 0; i < m.x.size(); ++i) {
    m.dx.push_back(vel(rng) / s.fps);
    m.dz.push_back(vel(rng) / s.fps);
  }
  piv::PivOptions popt;
  popt.windows_px = {64, 32};
  const auto acc = measure("gas-gamma50-1ms", s, m, popt, 2);
  ASSERT_GT(acc.windows, 20);
  // Measured (seeds 1-6): RMS error 15-21 px/frame against a truth of 11-12 px/frame
  // RMS, only 32-43 % of the vectors pass validation: PIV reports no usable velocity.
  // 5 px/frame is >15 x the gas-like tolerance.
  EXPECT_GT(acc.rms_px, 5.0);

  // The same gas filmed 10 times faster (0.1 ms between frames, 1.3 px/frame s.d.):
  // grains now move about a tenth of a diameter, most vectors validate again and the
  // error drops below the truth's size, but it stays of the same order (measured
  // 0.86-0.94 px/frame RMS against 1.1 px/frame truth, 80-85 % valid, seeds 1-3):
  // the 2-4 grains of a window move independently, and one correlation peak cannot
  // give their mean. PIV measures a coarse-grained flow that is smooth over a window;
  // a granular gas has none (here its mean flow is zero) and needs particle tracking.
  SimSpec fast = s;
  fast.fps = 10 * s.fps;
  for (std::size_t i = 0; i < m.x.size(); ++i) m.dx[i] /= 10, m.dz[i] /= 10;
  const auto acc10 = measure("gas-gamma50-0.1ms", fast, m, popt, 2);
  EXPECT_LT(acc10.rms_px, acc10.truth_rms_px);
  EXPECT_GT(acc10.valid_fraction, acc.valid_fraction);
}

// `shakelab compare --overlay piv`: a dense bed translating rigidly by (1.0, -0.5)
// px/frame (x right, y down), rendered to a movie ("the experiment") and compared with
// its own simulation file. Both panels' mean PIV fields must give that displacement.
TEST(CompareCli, PivOverlayAndMeanFieldsOfARigidlyMovingBed) {
  SimSpec s = base_spec(1000);
  s.height_d = 20;
  s.frames = std::max(4, static_cast<int>(std::lround(8 * test::test_scale())));
  const double d = s.diameter_m, px = d / 10, L = s.length_d * d;
  const double du = 1.0 * px, dz = 0.5 * px;  // image v = -0.5 px/frame (upward)
  std::mt19937_64 rng(test::test_seed(1));
  Motion m;
  const double dz_row = std::sqrt(3.0) / 2 * d;
  for (int j = 0; 0.6 * d + j * dz_row < (s.height_d - 1.5) * d; ++j)
    for (int i = 0; i < static_cast<int>(s.length_d); ++i) m.add((i + 0.5 * (j % 2)) * d, 0.6 * d, 0.6 * d + j * dz_row, species(rng));
  SimData data;
  data.species = m.species;
  for (int f = 0; f < s.frames; ++f) {
    data.time_s.push_back(f / s.fps);
    data.box_z_m.push_back(0.0);
    for (std::size_t i = 0; i < m.x.size(); ++i) {
      data.position_m.push_back(static_cast<float>(std::fmod(m.x[i] + f * du, L)));  // wraps at the walls
      data.position_m.push_back(static_cast<float>(m.y[i]));
      data.position_m.push_back(static_cast<float>(m.z[i] + f * dz));
    }
  }
  s.particles = static_cast<int>(m.x.size());
  const auto dir = test::scratch_dir();
  const auto sim = (dir / "run.h5").string(), exp = (dir / "exp.h5").string(), out = (dir / "sbs.h5").string();
  test::write_sim_file(sim, s, data);
  auto r = test::run_cli({"render", sim, "-o", exp, "--render-width", "516", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = test::run_cli({"compare", exp, sim, "-o", out, "-q", "--overlay", "piv", "--piv-windows", "64,32"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "sbs_piv.png"));
  EXPECT_EQ(vision::open_movie(out)->info().frame_count, s.frames);
  // "experiment u = U v = V; simulation u = U v = V". Medians of the mean fields: the
  // walls and base (static) and the wrap-around column are a minority of the windows.
  // 0.05 px: dense-texture PIV is good to ~0.03 px (DenseRigidBedToATenthOfAPixel).
  for (const char* which : {"experiment u = ", "simulation u = "}) {
    const auto at = r.output.find(which);
    ASSERT_NE(at, std::string::npos) << r.output;
    const double u = std::stod(r.output.substr(at + std::string(which).size()));
    const auto vat = r.output.find("v = ", at);
    const double v = std::stod(r.output.substr(vat + 4));
    EXPECT_NEAR(u, 1.0, 0.05) << which << r.output;
    EXPECT_NEAR(v, -0.5, 0.05) << which << r.output;
  }
  // Bad PIV options: one line naming the option, no output left behind.
  std::filesystem::remove(out);
  std::filesystem::remove(dir / "sbs_piv.png");
  std::filesystem::remove(dir / "sbs_profiles.png");
  r = test::run_cli({"compare", exp, sim, "-o", out, "-q", "--overlay", "piv", "--piv-windows", "1024"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--piv-windows"), std::string::npos) << r.output;
  r = test::run_cli({"compare", exp, sim, "-o", out, "-q", "--overlay", "arrows"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("binary, profile or piv"), std::string::npos) << r.output;
  for (const auto& name : test::list_dir(dir)) EXPECT_EQ(name.find("sbs"), std::string::npos) << name;
}

}  // namespace
}  // namespace shakelab::sim
