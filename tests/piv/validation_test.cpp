// Tests of libpiv/src/validation.cpp: the iterative and cluster median tests, the
// image-matching check, on a synthetic pair with an injected coherent cluster of
// wrong vectors and on the shared real pairs (test5, UVMAT Karman).
#include "shakelab/piv/validation.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <optional>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <random>
#include <opencv2/imgcodecs.hpp>

#include "shakelab/piv/analysis.hpp"
#include "shakelab/piv/correlator.hpp"
#include "shakelab/piv/synthetic_flow.hpp"
#include "shakelab/vision/auto_mask.hpp"
#include "shakelab/vision/base.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/synthetic.hpp"
#include "test_support.hpp"

namespace sp = shakelab::piv;
namespace sv = shakelab::vision;

namespace {

sp::FloatImage to_float_image(const sv::Image<std::uint16_t>& img, int bits) {
  sp::FloatImage out;
  sp::to_float(img.view(), bits, out);
  return out;
}

// A uniform (2.5, 1.25) px pair, 256 x 256, and its analysis.
struct Uniform {
  sp::FloatImage a, b;
  sp::VectorField field;
};
Uniform uniform_pair(const sp::ValidationOptions& v) {
  sp::FlowOptions flow;
  sp::ParticleOptions part;
  part.seed = shakelab::test::test_seed(21);
  const auto pair = sp::render_pair(flow, part);
  Uniform u{to_float_image(pair.a, pair.bit_depth), to_float_image(pair.b, pair.bit_depth), {}};
  sp::PivOptions opt;
  opt.validation = v;
  sp::PivAnalyzer an(opt);
  u.field = an.analyze(u.a, u.b);
  return u;
}

// Injects a 3 x 4 block (12 vectors) of one wrong value, flagged valid, as a
// predictor locked on a wrong peak would leave it: the Karman example.
void inject_cluster(sp::VectorField& f, int ix0, int iy0) {
  for (int iy = iy0; iy < iy0 + 3; ++iy)
    for (int ix = ix0; ix < ix0 + 4; ++ix) {
      const auto i = f.at(ix, iy);
      f.u[i] = 6.82f;
      f.v[i] = -5.23f;
      f.flag[i] = sp::Flag::kValid;
    }
}

std::size_t cluster_count(const sp::VectorField& f, int ix0, int iy0, sp::Flag flag) {
  std::size_t n = 0;
  for (int iy = iy0; iy < iy0 + 3; ++iy)
    for (int ix = ix0; ix < ix0 + 4; ++ix) n += f.flag[f.at(ix, iy)] == flag;
  return n;
}

}  // namespace

TEST(MedianTests, CoherentClusterPassesOneSweepButNotTheClusterPass) {
  sp::ValidationOptions old;  // the single-sweep 3x3 test alone
  old.median_iterative = false;
  old.cluster_radius = 0;
  old.match_margin = 0;
  auto u = uniform_pair(old);
  ASSERT_EQ(u.field.count(sp::Flag::kValid), u.field.size());
  const int ix0 = u.field.nx / 2 - 2, iy0 = u.field.ny / 2 - 1;
  auto f = u.field;
  inject_cluster(f, ix0, iy0);
  sp::detect_outliers(f, old);
  // In 3x3 most cluster vectors have a majority of cluster neighbours: they pass.
  EXPECT_GT(cluster_count(f, ix0, iy0, sp::Flag::kValid), 6u);
  f = u.field;
  inject_cluster(f, ix0, iy0);
  sp::ValidationOptions now;  // defaults: iterative + 5x5 cluster pass
  const auto rejected = sp::detect_outliers(f, now);
  EXPECT_EQ(cluster_count(f, ix0, iy0, sp::Flag::kInvalid), 12u);
  EXPECT_EQ(rejected, 12u);  // and nothing else on a uniform flow
  sp::replace_outliers(f, now);
  // Replacement from valid neighbours only: the inner two cluster vectors have no
  // valid neighbour left in 3x3 and stay invalid; the rest get the true flow.
  for (int iy = iy0; iy < iy0 + 3; ++iy)
    for (int ix = ix0; ix < ix0 + 4; ++ix) {
      const auto i = f.at(ix, iy);
      if (f.flag[i] != sp::Flag::kReplaced) continue;
      EXPECT_NEAR(f.u[i], 2.5, 0.1);
      EXPECT_NEAR(f.v[i], 1.25, 0.1);
    }
}

TEST(MedianTests, IterativeTestKeepsTheRightNeighbourOfASpike) {
  // Two spikes side by side on a uniform field: a single sweep computes each
  // vector's median with both spikes present; the iterative test removes the worst
  // first and re-tests. Either way both go and no right vector goes.
  sp::VectorField f;
  f.resize(9, 9);
  for (int i = 0; i < 9; ++i) f.x_px.push_back(8.0 * i + 8), f.y_px.push_back(8.0 * i + 8);
  for (std::size_t i = 0; i < f.size(); ++i) f.u[i] = 1, f.v[i] = 0, f.peak_ratio[i] = 3, f.correlation[i] = 0.8f;
  f.u[f.at(4, 4)] = 9;
  f.u[f.at(5, 4)] = 5;
  sp::ValidationOptions opt;
  EXPECT_EQ(sp::detect_outliers(f, opt), 2u);
  EXPECT_EQ(f.flag[f.at(4, 4)], sp::Flag::kInvalid);
  EXPECT_EQ(f.flag[f.at(5, 4)], sp::Flag::kInvalid);
}

TEST(ImageMatch, RejectsAnInjectedClusterAndKeepsTheTrueField) {
  auto u = uniform_pair({});
  const int ix0 = u.field.nx / 2 - 2, iy0 = u.field.ny / 2 - 1;
  auto f = u.field;
  inject_cluster(f, ix0, iy0);
  sp::ValidationOptions opt;
  const auto s = sp::image_match_check(u.a, u.b, f, {}, opt, 2);
  // Every cluster vector is beaten by the 5x5 median or the replaced value...
  EXPECT_EQ(cluster_count(f, ix0, iy0, sp::Flag::kValid), 0u);
  EXPECT_EQ(s.rejected_valid, 12u);  // ...and no right vector is touched:
  for (int iy = 0; iy < f.ny; ++iy)
    for (int ix = 0; ix < f.nx; ++ix) {
      const auto i = f.at(ix, iy);
      const bool in = ix >= ix0 && ix < ix0 + 4 && iy >= iy0 && iy < iy0 + 3;
      if (!in) {
        EXPECT_EQ(f.flag[i], u.field.flag[i]);
        EXPECT_EQ(f.u[i], u.field.u[i]);
      } else if (f.flag[i] == sp::Flag::kReplaced) {
        // The neighbours' median: the measured flow, within its error (0.2 px).
        EXPECT_NEAR(f.u[i], 2.5, 0.2);
        EXPECT_NEAR(f.v[i], 1.25, 0.2);
      }
    }
  // The true displacement matches the images far better than the cluster's.
  const double x = u.field.x_px[4], y = u.field.y_px[4];
  EXPECT_GT(sp::window_zncc(u.a, u.b, x, y, 2.5, 1.25, 16), 0.9);
  EXPECT_LT(sp::window_zncc(u.a, u.b, x, y, 6.82, -5.23, 16), 0.5);
}

namespace {

// An independent judge of a field on a real pair: for every valid or replaced
// vector, candidates are the three highest peaks of a plain correlation (no
// deformation, no predictor) of 2n-px windows centred on the vector, zero, and the
// median of its valid 5x5 neighbours; a vector is "beaten" when one of them
// matches the images (window_zncc) better by more than `margin` both in the n x n
// window and in the concentric 2n x 2n one. (SHAKELAB_JUDGE_VERBOSE=1 lists them.)
struct Point {
  double x, y, u, v;
};

// The judge's own candidates at (x, y): zero and the three highest peaks of a plain
// correlation (no deformation, no predictor) of 2n-px windows centred there.
class PlainCandidates {
 public:
  explicit PlainCandidates(int n)
      : m_(2 * n), plans_(std::make_shared<const sp::FftPlans>(2 * n)), corr_(plans_),
        wa_(static_cast<std::size_t>(m_) * m_), wb_(wa_.size()), plane_(wa_.size()) {}
  std::vector<std::pair<double, double>> at(const sp::FloatImage& a, const sp::FloatImage& b, double x, double y) {
    std::vector<std::pair<double, double>> c{{0.0, 0.0}};
    const int x0 = static_cast<int>(std::lround(x)) - m_ / 2, y0 = static_cast<int>(std::lround(y)) - m_ / 2;
    const double ea = window(a, x0, y0, wa_), eb = window(b, x0, y0, wb_);
    if (!(ea > 0 && eb > 0)) return c;
    corr_.correlate(wa_.data(), wb_.data(), plane_.data());
    for (auto& q : plane_) q = static_cast<float>(q / std::sqrt(ea * eb));
    for (int k = 0; k < 3; ++k) {
      const auto p = sp::find_peak(plane_.data(), m_, sp::SubpixelMethod::kGauss3);
      if (!p.found) break;
      c.emplace_back(p.dx, p.dy);
      const int cx = static_cast<int>(std::lround(p.dx)), cy = static_cast<int>(std::lround(p.dy));
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx)
          plane_[static_cast<std::size_t>((((cy + dy) % m_ + m_) % m_) * m_ + (((cx + dx) % m_ + m_) % m_))] = 0;
    }
    return c;
  }

 private:
  double window(const sp::FloatImage& img, int x0, int y0, std::vector<float>& w) const {
    double mean = 0;
    for (int y = 0; y < m_; ++y)
      for (int x = 0; x < m_; ++x) {
        const float v = img(std::clamp(x0 + x, 0, img.width() - 1), std::clamp(y0 + y, 0, img.height() - 1));
        w[static_cast<std::size_t>(y * m_ + x)] = v;
        mean += v;
      }
    mean /= static_cast<double>(w.size());
    double e = 0;
    for (auto& v : w) v = static_cast<float>(v - mean), e += v * v;
    return e;
  }
  int m_;
  std::shared_ptr<const sp::FftPlans> plans_;
  sp::FftCorrelator corr_;
  std::vector<float> wa_, wb_, plane_;
};

// The candidate (>= 0.5 px from the value) that matches the images better by more than
// `margin` both in the n x n window and in the concentric 2n x 2n one, if any. (A
// maximum over the ~(2n)^2 displacements of the plain plane is biased upward in one
// n x n window: measured on Karman, 70 % of the candidates that beat a vector by 0.1 in
// n x n lie 5-16 px away in sparse regions; the 2n x 2n confirmation removes them.)
std::optional<std::pair<double, double>> beaten_by(const sp::FloatImage& a, const sp::FloatImage& b, const Point& p,
                                                   const std::vector<std::pair<double, double>>& candidates, int n,
                                                   double margin) {
  const double own = sp::window_zncc(a, b, p.x, p.y, p.u, p.v, n), own2 = sp::window_zncc(a, b, p.x, p.y, p.u, p.v, 2 * n);
  for (const auto& c : candidates)
    if (std::hypot(c.first - p.u, c.second - p.v) >= 0.5 &&
        sp::window_zncc(a, b, p.x, p.y, c.first, c.second, n) > own + margin &&
        sp::window_zncc(a, b, p.x, p.y, c.first, c.second, 2 * n) > own2 + margin)
      return c;
  return std::nullopt;
}

// The reported values (valid or replaced) of a field, as points.
std::vector<Point> reported_points(const sp::VectorField& f) {
  std::vector<Point> p;
  for (int iy = 0; iy < f.ny; ++iy)
    for (int ix = 0; ix < f.nx; ++ix) {
      const auto i = f.at(ix, iy);
      if (f.flag[i] == sp::Flag::kValid || f.flag[i] == sp::Flag::kReplaced)
        p.push_back({f.x_px[static_cast<std::size_t>(ix)], f.y_px[static_cast<std::size_t>(iy)], f.u[i], f.v[i]});
    }
  return p;
}

struct Judged {
  std::size_t values = 0, beaten = 0;
};
Judged judge(const sp::FloatImage& a, const sp::FloatImage& b, const sp::VectorField& f, double margin) {
  Judged j;
  const int n = f.window_px;
  PlainCandidates plain(n);
  for (int iy = 0; iy < f.ny; ++iy)
    for (int ix = 0; ix < f.nx; ++ix) {
      const auto i = f.at(ix, iy);
      if (f.flag[i] != sp::Flag::kValid && f.flag[i] != sp::Flag::kReplaced) continue;
      ++j.values;
      const double x = f.x_px[static_cast<std::size_t>(ix)], y = f.y_px[static_cast<std::size_t>(iy)];
      auto c = plain.at(a, b, x, y);
      std::vector<float> nu, nv;
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) {
          const int jx = ix + dx, jy = iy + dy;
          if ((!dx && !dy) || jx < 0 || jy < 0 || jx >= f.nx || jy >= f.ny) continue;
          if (f.flag[f.at(jx, jy)] != sp::Flag::kValid) continue;
          nu.push_back(f.u[f.at(jx, jy)]);
          nv.push_back(f.v[f.at(jx, jy)]);
        }
      if (!nu.empty()) {
        std::nth_element(nu.begin(), nu.begin() + static_cast<std::ptrdiff_t>(nu.size() / 2), nu.end());
        std::nth_element(nv.begin(), nv.begin() + static_cast<std::ptrdiff_t>(nv.size() / 2), nv.end());
        c.emplace_back(nu[nu.size() / 2], nv[nv.size() / 2]);
      }
      const auto by = beaten_by(a, b, {x, y, f.u[i], f.v[i]}, c, n, margin);
      if (by) {
        ++j.beaten;
        if (std::getenv("SHAKELAB_JUDGE_VERBOSE"))
          std::printf("beaten: (%d,%d) at (%.0f,%.0f) flag %d value (%.2f,%.2f) zncc %.3f by (%.2f,%.2f) zncc %.3f\n", ix,
                      iy, x, y, static_cast<int>(f.flag[i]), f.u[i], f.v[i], sp::window_zncc(a, b, x, y, f.u[i], f.v[i], n),
                      by->first, by->second, sp::window_zncc(a, b, x, y, by->first, by->second, n));
      }
    }
  return j;
}

sp::FloatImage load(const std::filesystem::path& p) {
  const cv::Mat m = cv::imread(p.string(), cv::IMREAD_GRAYSCALE);
  sp::FloatImage out(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) out(x, y) = m.at<std::uint8_t>(y, x) / 255.0f;
  return out;
}

// `max_beaten_pct`: the bound on the fraction of reported values that the judge
// finds clearly contradicted by the images.
void real_pair(const std::string& dir, const std::string& fa, const std::string& fb, double max_beaten_pct = 0.2) {
  const auto root = shakelab::test::shared_data(dir);
  if (root.empty() || !std::filesystem::exists(root / fa))
    GTEST_SKIP() << "shared data " << dir << " absent (../shared/data)";
  const auto a = load(root / fa), b = load(root / fb);
  ASSERT_GT(a.width(), 0);
  sp::PivOptions before;
  before.validation.median_iterative = false;
  before.validation.cluster_radius = 0;
  before.validation.match_margin = 0;
  const sp::PivOptions now;
  sp::PivSummary s1;
  const auto f0 = sp::PivAnalyzer(before).analyze(a, b), f1 = sp::PivAnalyzer(now).analyze(a, b, nullptr, &s1);
  const double margin = now.validation.match_margin;
  const auto j0 = judge(a, b, f0, margin), j1 = judge(a, b, f1, margin);
  const auto frac = [](std::size_t k, std::size_t n) { return n ? 100.0 * k / n : 0.0; };
  std::printf("%s: image-matching check rejected %zu valid and %zu replaced of %zu\n", dir.c_str(),
              s1.match.rejected_valid, s1.match.rejected_replaced, s1.match.checked);
  std::printf("%s: before: %zu values (%.1f %% replaced), beaten %zu (%.2f %%); now: %zu values (%.1f %% replaced), "
              "beaten %zu (%.2f %%), coverage now/before %.3f\n",
              dir.c_str(), j0.values, frac(f0.count(sp::Flag::kReplaced), f0.size()), j0.beaten, frac(j0.beaten, j0.values),
              j1.values, frac(f1.count(sp::Flag::kReplaced), f1.size()), j1.beaten, frac(j1.beaten, j1.values),
              static_cast<double>(j1.values) / std::max<std::size_t>(1, j0.values));
  const auto big = [](const sp::VectorField& f) {
    std::size_t k = 0;
    for (std::size_t i = 0; i < f.size(); ++i)
      k += (f.flag[i] == sp::Flag::kValid || f.flag[i] == sp::Flag::kReplaced) && std::hypot(f.u[i], f.v[i]) > 5;
    return k;
  };
  std::printf("%s: values longer than 5 px: before %zu, now %zu\n", dir.c_str(), big(f0), big(f1));
  // The criterion: no reported value that the images clearly contradict.
  // The judge's candidates differ from the check's (plain 2n-window peaks reach 16 px
  // away, the check's n-window peaks 8 px), so allow what it alone finds up to 0.2 %
  // of the values (measured 0 on test5, 0.06 % on Karman: docs/piv.md).
  EXPECT_LE(frac(j1.beaten, j1.values), max_beaten_pct);
  EXPECT_LE(j1.beaten, j0.beaten);
  // Coverage: at least 90 % of the vectors reported before stay values.
  EXPECT_GE(static_cast<double>(j1.values), 0.9 * static_cast<double>(j0.values));
}

}  // namespace

TEST(RealPairs, OpenPivTest5) { real_pair("openpiv_python_real_pairs/test5", "Pattern_1_A.tif", "Pattern_1_B.tif"); }

// Pairs the defaults were not chosen on (docs/piv.md): the bound is the fraction
// the issue measured for OpenPIV windef over its (held-out) real pairs, 1.2 %; the
// robust validation must also beat the plain median test on each. Measured: test2
// 0.29 %, test4 0.24 %, B005 0.46 % (strong vortex cores, where 16 px windows do not
// resolve the gradient). test3 is left out: its winning candidates lie a median 27 px
// away, sparse bright blobs aligning by chance (docs/piv.md).
constexpr double kWindefBeatenPct = 1.2;
TEST(RealPairs, OpenPivTest2StaticWall) {
  real_pair("openpiv_python_real_pairs/test2", "2image_00.tif", "2image_01.tif", kWindefBeatenPct);
}
TEST(RealPairs, OpenPivTest4Impeller) {
  // 2304 x 1720: ~20 s in Release, too long for the sanitizer build's scaled run.
  if (shakelab::test::test_scale() < 1) GTEST_SKIP() << "full-size pair: run only at SHAKELAB_TEST_SCALE = 1";
  real_pair("openpiv_python_real_pairs/test4", "Camera1-0101.tif", "Camera1-0102.tif", kWindefBeatenPct);
}
TEST(RealPairs, OpenPivDocsB005) {
  real_pair("openpiv_python_real_pairs/docs_images", "B005_1.tif", "B005_2.tif", kWindefBeatenPct);
}

TEST(RealPairs, UvmatKarman) {
  real_pair("fluidimage_uvmat_oseen_karman/Karman/Images", "Karman_01.bmp", "Karman_02.bmp");
}

namespace {
// The judge above for scattered vectors without neighbours (for a peer's field):
// candidates are zero and the three highest peaks of a plain 2n-px correlation.
std::size_t judge_points(const sp::FloatImage& a, const sp::FloatImage& b, const std::vector<Point>& pts, int n,
                         double margin) {
  PlainCandidates plain(n);
  std::size_t beaten = 0;
  for (const auto& p : pts) {
    const auto by = beaten_by(a, b, p, plain.at(a, b, p.x, p.y), n, margin);
    if (!by) continue;
    ++beaten;
    if (std::getenv("SHAKELAB_JUDGE_VERBOSE"))
      std::printf("beaten point (%.1f, %.1f) value (%.2f, %.2f) zncc %.3f by (%.2f, %.2f)\n", p.x, p.y, p.u, p.v,
                  sp::window_zncc(a, b, p.x, p.y, p.u, p.v, n), by->first, by->second);
  }
  return beaten;
}
}  // namespace

// The peer: UVMAT CIV1 on the same Karman pair (../shared/data SOURCE.md: X column,
// Y up, row = H - Y; V = -dy; flags -2 on the cylinder/masked vectors). Both fields
// judged alike (24 px windows, UVMAT's 25 px box rounded to even; no neighbour
// median, the peer's grid is scattered).
TEST(RealPairs, KarmanAgainstUvmatCiv) {
  const auto root = shakelab::test::shared_data("fluidimage_uvmat_oseen_karman/Karman");
  if (root.empty() || !std::filesystem::exists(root / "Images.civ/Karman_1-2.nc"))
    GTEST_SKIP() << "shared data fluidimage_uvmat_oseen_karman absent (../shared/data)";
  const auto a = load(root / "Images/Karman_01.bmp"), b = load(root / "Images/Karman_02.bmp");
  shakelab::vision::H5Reader nc((root / "Images.civ/Karman_1-2.nc").string());
  const auto X = nc.read<double>("/Civ1_X"), Y = nc.read<double>("/Civ1_Y"), U = nc.read<double>("/Civ1_U"),
             V = nc.read<double>("/Civ1_V"), F = nc.read<double>("/Civ1_F");
  std::vector<Point> peer;
  for (std::size_t i = 0; i < X.size(); ++i)
    if (F[i] == 0 && X[i] >= 0 && X[i] < a.width()) peer.push_back({X[i], a.height() - Y[i], U[i], -V[i]});
  const auto field = sp::PivAnalyzer(sp::PivOptions{}).analyze(a, b);
  const std::vector<Point> ours = reported_points(field);
  const double margin = sp::ValidationOptions{}.match_margin;
  const auto bp = judge_points(a, b, peer, 24, margin), bo = judge_points(a, b, ours, 24, margin);
  const double fp = 100.0 * bp / peer.size(), fo = 100.0 * bo / ours.size();
  // Coverage: the fraction of the image area with a reported vector, per grid cell.
  const double cover_peer = static_cast<double>(peer.size()) * 20 * 20 / (a.width() * a.height());
  const double cover_ours = static_cast<double>(ours.size()) * field.step_px * field.step_px / (a.width() * a.height());
  std::printf("Karman 1-2, judged in 24 px windows: UVMAT CIV1 %zu of %zu beaten (%.2f %%), area %.2f; shakelab %zu of "
              "%zu (%.2f %%), area %.2f\n",
              bp, peer.size(), fp, cover_peer, bo, ours.size(), fo, cover_ours);
  // The criterion: at least as often right as the peer, coverage >= 90 % of it.
  EXPECT_LE(fo, fp + 0.2);  // 0.2 %: one vector in 540 of the peer's grid is 0.19 %
  EXPECT_GE(cover_ours, 0.9 * cover_peer);
}


// The peers on OpenPIV's tutorial pair exp1 (../shared/data/openpiv_cxx_shift5px_and_exp1,
// SOURCE.md): the legacy OpenPIV C++/Qt result (660 vectors on a 16 px grid, y up:
// row = H - y, v = -dy) and openpiv-python's tutorial1 result (extended search area
// PIV, 32 px windows; coordinates and displacements scaled by 1/96.52, y up; flags 1 =
// replaced by the local mean). The flow is nearly uniform (about 5.2 px downward), so
// the judge's verdict does not hinge on exactly where each peer places its window
// centres. All fields are judged alike in 32 px windows (64 px confirmation).
TEST(RealPairs, Exp1AgainstOpenPiv) {
  const auto root = shakelab::test::shared_data("openpiv_cxx_shift5px_and_exp1/exp1");
  if (root.empty() || !std::filesystem::exists(root / "exp1_001_a.legacy_openpiv_cxx_result.txt"))
    GTEST_SKIP() << "shared data openpiv_cxx_shift5px_and_exp1 absent (../shared/data)";
  const auto a = load(root / "exp1_001_a.bmp"), b = load(root / "exp1_001_b.bmp");
  const double H = a.height();
  std::vector<Point> cxx, py;
  {
    std::ifstream in(root / "exp1_001_a.legacy_openpiv_cxx_result.txt");
    std::string line;
    std::getline(in, line);
    for (double x, y, u, v, snr, valid, filtered, inten; in >> x >> y >> u >> v >> snr >> valid >> filtered >> inten;)
      if (valid == 1 && filtered == 0) cxx.push_back({x, H - y, u, -v});
  }
  {
    std::ifstream in(root / "test_data.openpiv_python_tutorial1_result.vec");
    std::string line;
    std::getline(in, line);
    constexpr double kScale = 96.52;  // the tutorial's scaling_factor (SOURCE.md)
    for (double x, y, u, v, flag, mask; in >> x >> y >> u >> v >> flag >> mask;)
      if (mask == 0) py.push_back({x * kScale, H - y * kScale, u * kScale, -v * kScale});
  }
  ASSERT_GT(cxx.size(), 600u);
  ASSERT_GT(py.size(), 50u);
  // Like for like: final 32 px windows as the peers (64 -> 32, step 16 as the C++
  // grid), and the default 64 -> 32 -> 16 field.
  sp::PivOptions o32;
  o32.windows_px = {64, 32};
  const auto f32 = sp::PivAnalyzer(o32).analyze(a, b), f16 = sp::PivAnalyzer(sp::PivOptions{}).analyze(a, b);
  const auto ours32 = reported_points(f32), ours16 = reported_points(f16);
  // The peers' mean displacement agrees with ours: the conversions above are right.
  const auto mean_v = [](const std::vector<Point>& p) {
    double s = 0;
    for (const auto& q : p) s += q.v;
    return s / static_cast<double>(p.size());
  };
  EXPECT_NEAR(mean_v(cxx), mean_v(ours32), 0.5);
  EXPECT_NEAR(mean_v(py), mean_v(ours32), 0.5);
  const double margin = sp::ValidationOptions{}.match_margin;
  const auto bc = judge_points(a, b, cxx, 32, margin), bp = judge_points(a, b, py, 32, margin),
             b32 = judge_points(a, b, ours32, 32, margin), b16 = judge_points(a, b, ours16, 16, margin),
             b16at32 = judge_points(a, b, ours16, 32, margin);
  const auto pct = [](std::size_t k, std::size_t n) { return 100.0 * static_cast<double>(k) / static_cast<double>(n); };
  const double area = a.width() * H;
  const double cover_cxx = static_cast<double>(cxx.size()) * 16 * 16 / area,
               cover32 = static_cast<double>(ours32.size()) * f32.step_px * f32.step_px / area,
               cover16 = static_cast<double>(ours16.size()) * f16.step_px * f16.step_px / area;
  std::printf("exp1, 32 px windows: OpenPIV C++ %zu of %zu beaten (%.2f %%), area %.2f; openpiv-python tutorial1 %zu "
              "of %zu (%.2f %%); shakelab 64-32 %zu of %zu (%.2f %%), area %.2f\n",
              bc, cxx.size(), pct(bc, cxx.size()), cover_cxx, bp, py.size(), pct(bp, py.size()), b32, ours32.size(),
              pct(b32, ours32.size()), cover32);
  std::printf("exp1, shakelab 64-32-16: %zu of %zu beaten in its 16 px windows (%.2f %%), %zu (%.2f %%) in 32 px "
              "windows; area %.2f\n",
              b16, ours16.size(), pct(b16, ours16.size()), b16at32, pct(b16at32, ours16.size()), cover16);
  // The criterion against the peers, like for like: at least as often right
  // (0.2 %: about one vector of the C++ peer's 660), coverage >= 90 % of the dense peer.
  EXPECT_LE(pct(b32, ours32.size()), pct(bc, cxx.size()) + 0.2);
  EXPECT_LE(pct(b32, ours32.size()), pct(bp, py.size()) + 0.2);
  EXPECT_GE(cover32, 0.9 * cover_cxx);
  // The default field, judged in the windows it reports on (as RealPairs above).
  EXPECT_LE(pct(b16, ours16.size()), 0.2);
  EXPECT_GE(cover16, 0.9 * cover_cxx);
}

namespace {
// A pair with a static bright textured block (a wall or needle, as in test2) and a
// moving base plate with a faint texture of its own (moves with the plate, so plain
// PIV measures it), over a uniform particle flow.
struct MaskScene {
  sp::FloatImage a, b;
  double base_a = 200.3, base_b = 202.6;  // plate moves down 2.3 px
  int bx0 = 170, bx1 = 230, by0 = 40, by1 = 120;
};
MaskScene mask_scene() {
  MaskScene m;
  sp::FlowOptions flow;
  sp::ParticleOptions part;
  part.seed = shakelab::test::test_seed(31);
  part.noise_sigma = 0.01;
  const auto pair = sp::render_pair(flow, part);
  m.a = to_float_image(pair.a, pair.bit_depth);
  m.b = to_float_image(pair.b, pair.bit_depth);
  std::mt19937_64 rng(part.seed + 1);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  std::uniform_real_distribution<float> speckle(0.0f, 0.25f);
  sv::Image<float> block(m.bx1 - m.bx0, m.by1 - m.by0);
  for (std::size_t i = 0; i < block.size(); ++i) block.data()[i] = 0.65f + speckle(rng);
  const auto paint = [&](sp::FloatImage& img, double base) {
    for (int y = 0; y < img.height(); ++y)
      for (int x = 0; x < img.width(); ++x) {
        if (x >= m.bx0 && x < m.bx1 && y >= m.by0 && y < m.by1)
          img(x, y) = block(x - m.bx0, y - m.by0) + noise(rng);
        // Plate: area coverage of the row, texture fixed to the plate (y - base).
        const double cov = std::clamp(y + 1.0 - base, 0.0, 1.0);
        if (cov > 0) {
          const double tex = 0.6 + 0.03 * std::sin(2 * std::numbers::pi * x / 23.0) *
                                       std::sin(2 * std::numbers::pi * (y + 0.5 - base) / 17.0);
          img(x, y) = static_cast<float>((1 - cov) * img(x, y) + cov * tex + noise(rng));
        }
      }
  };
  paint(m.a, m.base_a);
  paint(m.b, m.base_b);
  return m;
}

// Vectors whose window lies mostly on the block or on the plate.
std::size_t reported_on_structures(const sp::VectorField& f, const MaskScene& m) {
  std::size_t n = 0;
  for (int iy = 0; iy < f.ny; ++iy)
    for (int ix = 0; ix < f.nx; ++ix) {
      const double x = f.x_px[static_cast<std::size_t>(ix)], y = f.y_px[static_cast<std::size_t>(iy)];
      const bool on_block = x > m.bx0 + 4 && x < m.bx1 - 4 && y > m.by0 + 4 && y < m.by1 - 4;
      const bool on_plate = y > m.base_b + 4;
      const auto fl = f.flag[f.at(ix, iy)];
      if ((on_block || on_plate) && (fl == sp::Flag::kValid || fl == sp::Flag::kReplaced)) ++n;
    }
  return n;
}
}  // namespace

TEST(AutoMask, StaticWallAndMovingPlateAreMaskedNotValid) {
  const auto m = mask_scene();
  const sp::PivAnalyzer an{sp::PivOptions{}};
  const auto plain = an.analyze(m.a, m.b);
  // Without a mask PIV reports vectors on both structures (the problem).
  EXPECT_GT(reported_on_structures(plain, m), 10u);
  sv::AutoMaskOptions opt;
  const auto statics = sv::static_mask_from_pair(m.a, m.b, opt);
  const auto walls = sv::detect_walls(m.a.view());
  const auto ba = sv::detect_base(m.a.view(), walls, {}), bb = sv::detect_base(m.b.view(), walls, {});
  ASSERT_TRUE(ba.found && bb.found) << ba.reason << " / " << bb.reason;
  // The plate edge to 0.3 px (the base tests' bound) in both frames.
  EXPECT_NEAR(ba.row_px, m.base_a, 0.3);
  EXPECT_NEAR(bb.row_px, m.base_b, 0.3);
  sv::Image<std::uint8_t> mask;
  sv::compose_mask(mask, m.a.width(), m.a.height(), &statics, &walls, std::min(ba.row_px, bb.row_px), nullptr, opt);
  // Most of the block's pixels are found static; few particle pixels are.
  std::size_t in_block = 0, outside = 0, outside_total = 0;
  for (int y = 0; y < m.a.height(); ++y)
    for (int x = 0; x < m.a.width(); ++x) {
      // The block shrunk by half the statistics box (whose edge rows see the flow).
      const int e = opt.pair_box_px / 2;
      const bool core = x >= m.bx0 + e && x < m.bx1 - e && y >= m.by0 + e && y < m.by1 - e;
      if (core) in_block += statics(x, y) != 0;
      if (x >= m.bx0 - e && x < m.bx1 + e && y >= m.by0 - e && y < m.by1 + e) continue;
      if (y < m.base_a - 5) outside += statics(x, y) != 0, ++outside_total;
    }
  EXPECT_GT(in_block, 0.98 * (m.bx1 - m.bx0 - 8) * (m.by1 - m.by0 - 8));
  EXPECT_LT(outside, 0.02 * outside_total);
  const auto masked = an.analyze(m.a, m.b, &mask);
  EXPECT_EQ(reported_on_structures(masked, m), 0u);
  // The flow itself is still measured: most vectors away from the structures valid.
  std::size_t flow = 0, flow_valid = 0;
  for (int iy = 0; iy < masked.ny; ++iy)
    for (int ix = 0; ix < masked.nx; ++ix) {
      const double x = masked.x_px[static_cast<std::size_t>(ix)], y = masked.y_px[static_cast<std::size_t>(iy)];
      if (x > m.bx0 - 16 && x < m.bx1 + 16 && y > m.by0 - 16 && y < m.by1 + 16) continue;
      if (y > m.base_a - 16) continue;
      ++flow;
      flow_valid += masked.flag[masked.at(ix, iy)] == sp::Flag::kValid;
    }
  EXPECT_GT(flow_valid, 0.95 * flow);
}

// `shakelab piv MOVIE --mask auto` on a kinematic movie (synth-bed: moving plate,
// particles on it): no vector whose window reaches the plate is reported.
TEST(AutoMaskCli, NoVectorsOnTheMovingPlate) {
  const auto dir = shakelab::test::scratch_dir();
  const auto movie = (dir / "bed.h5").string(), out = (dir / "piv.h5").string();
  auto r = shakelab::test::run_cli({"synth-bed", "-o", movie, "--frames", "6", "--width", "256", "--height", "128",
                                    "--base-row", "100", "--amplitude-px", "8", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = shakelab::test::run_cli({"piv", movie, "--fps", "1000", "-o", out, "--mask", "auto", "-q", "--no-pictures"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("auto mask: base"), std::string::npos) << r.output;
  shakelab::vision::H5Reader h5(out);
  std::vector<hsize_t> dims;
  const auto flag = h5.read<std::uint8_t>("/piv/flag", &dims);
  const auto y = h5.read<float>("/piv/y");
  const auto fa = h5.read<std::int64_t>("/piv/frame_a");
  ASSERT_EQ(dims.size(), 3u);
  const std::size_t per = dims[1] * dims[2];
  sv::SyntheticBedOptions bed;  // the defaults synth-bed used, with the options above
  bed.width_px = 256;
  bed.height_px = 128;
  bed.base_rest_row = 100;
  bed.amplitude_px = 8;
  sv::SyntheticBed model(bed);
  std::size_t on_plate = 0, near = 0;
  for (std::size_t p = 0; p < dims[0]; ++p) {
    // Highest plate position over the pair (the plate moves during it).
    const double base = std::min(model.base_row(fa[p] / 1000.0), model.base_row((fa[p] + 1) / 1000.0));
    for (std::size_t i = 0; i < per; ++i) {
      const auto fl = static_cast<sp::Flag>(flag[p * per + i]);
      const bool value = fl == sp::Flag::kValid || fl == sp::Flag::kReplaced;
      // A 16 px final window centred at y reaches the plate when y + 8 > base.
      if (y[i] + 8 > base + 1) on_plate += value, ++near;
    }
  }
  EXPECT_GT(near, 0u);
  EXPECT_EQ(on_plate, 0u);
}

// `--mask auto --ensemble`: one mask for the summed correlation, the union of every
// pair's, so no vector whose window the plate reaches in ANY frame carries a value.
TEST(AutoMaskCli, EnsembleMasksThePlateOfEveryPair) {
  const auto dir = shakelab::test::scratch_dir();
  const auto movie = (dir / "bed.h5").string(), out = (dir / "piv.h5").string();
  auto r = shakelab::test::run_cli({"synth-bed", "-o", movie, "--frames", "8", "--width", "256", "--height", "128",
                                    "--base-row", "100", "--amplitude-px", "8", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = shakelab::test::run_cli(
      {"piv", movie, "--fps", "1000", "-o", out, "--mask", "auto", "--ensemble", "--no-pictures"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("union of 7 pairs"), std::string::npos) << r.output;
  shakelab::vision::H5Reader h5(out);
  EXPECT_EQ(h5.attr_int("/piv", "ensemble_pairs"), 7);
  const auto flag = h5.read<std::uint8_t>("/piv/flag");
  const auto y = h5.read<float>("/piv/y");
  sv::SyntheticBedOptions bed;
  bed.width_px = 256;
  bed.height_px = 128;
  bed.base_rest_row = 100;
  bed.amplitude_px = 8;
  sv::SyntheticBed model(bed);
  double highest = 1e9;  // smallest row the plate reaches over the 8 frames
  for (int k = 0; k < 8; ++k) highest = std::min(highest, model.base_row(k / 1000.0));
  std::size_t on_plate = 0, near = 0, values = 0;
  for (std::size_t i = 0; i < flag.size(); ++i) {
    const auto fl = static_cast<sp::Flag>(flag[i]);
    const bool value = fl == sp::Flag::kValid || fl == sp::Flag::kReplaced;
    values += value;
    if (y[i] + 8 > highest + 1) on_plate += value, ++near;  // 16 px final windows
  }
  EXPECT_GT(near, 0u);
  EXPECT_GT(values, 0u);  // the bed above the plate still has vectors
  EXPECT_EQ(on_plate, 0u);
}

// The float ZNCC that the image-matching check asks first agrees with the double
// one far inside the check's guard band (1e-3): windows of 15, 16, 17 and 32 px at
// random places, shifts and fractional positions, borders included (the sampling
// replicates them), on the particle pair and on a pair of the pair swapped.
TEST(ImageMatch, FastZnccAgreesWithTheDefinition) {
  const auto u = uniform_pair({});
  const auto seed = shakelab::test::test_seed(77);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> pos(-4.0, static_cast<double>(u.a.width()) + 4.0), d(-8.0, 8.0);
  double worst = 0;
  for (int n : {15, 16, 17, 32})
    for (int k = 0; k < 200; ++k) {
      const double x = pos(rng), y = pos(rng), du = d(rng), dv = d(rng);
      const double z = sp::window_zncc(u.a, u.b, x, y, du, dv, n), zf = sp::window_zncc_float(u.a, u.b, x, y, du, dv, n);
      const double zs = sp::window_zncc(u.b, u.a, x, y, du, dv, n), zsf = sp::window_zncc_float(u.b, u.a, x, y, du, dv, n);
      worst = std::max({worst, std::abs(z - zf), std::abs(zs - zsf)});
    }
  std::printf("float vs double ZNCC: worst difference %.2e\n", worst);
  // 1e-4: ten times below the guard band; float rounding of 4 + 4 taps and of
  // sums over <= 1024 values in [0, 1] gives ~1e-6.
  EXPECT_LT(worst, 1e-4);
}

namespace {
// The normalised median test as its definition states it (Westerweel & Scarano
// 2005; the iterative rounds and the cluster pass as field.hpp describes them), with
// std::sort for every median: the reference for the vectorised residuals of
// validation.cpp (networks, four vectors at once, the residual median by windows).
double reference_residual(const sp::VectorField& f, int ix, int iy, int r, double eps) {
  std::vector<float> u, v;
  for (int jy = std::max(0, iy - r); jy <= std::min(f.ny - 1, iy + r); ++jy)
    for (int jx = std::max(0, ix - r); jx <= std::min(f.nx - 1, ix + r); ++jx) {
      const auto j = f.at(jx, jy);
      if ((jx == ix && jy == iy) || f.flag[j] != sp::Flag::kValid) continue;
      u.push_back(f.u[j]);
      v.push_back(f.v[j]);
    }
  const std::size_t n = u.size();
  if (n < 2) return -1;
  const auto median = [](std::vector<double> s) {
    std::sort(s.begin(), s.end());
    const std::size_t m = s.size() / 2;
    return s.size() % 2 ? s[m] : 0.5 * (s[m - 1] + s[m]);
  };
  double q = 0;
  for (const auto* w : {&u, &v}) {
    std::vector<float> s = *w;
    std::sort(s.begin(), s.end());
    const double m = n % 2 ? s[n / 2] : 0.5 * (static_cast<double>(s[n / 2 - 1]) + static_cast<double>(s[n / 2]));
    std::vector<double> res;
    for (float x : s) res.push_back(std::abs(x - m));
    const double self = w == &u ? f.u[f.at(ix, iy)] : f.v[f.at(ix, iy)];
    q = std::max(q, std::abs(self - m) / (median(res) + eps));
  }
  return q;
}

void reference_pass(sp::VectorField& f, int r, double threshold, double eps) {
  std::vector<double> res(f.size(), -1);
  std::vector<char> suspect(f.size());
  for (std::size_t i = 0; i < f.size(); ++i) suspect[i] = f.flag[i] == sp::Flag::kValid;
  for (;;) {
    for (int iy = 0; iy < f.ny; ++iy)
      for (int ix = 0; ix < f.nx; ++ix) {
        const auto i = f.at(ix, iy);
        res[i] = suspect[i] && f.flag[i] == sp::Flag::kValid ? reference_residual(f, ix, iy, r, eps) : -1;
        suspect[i] = res[i] > threshold;
      }
    std::vector<std::size_t> out;
    for (int iy = 0; iy < f.ny; ++iy)
      for (int ix = 0; ix < f.nx; ++ix) {
        const auto i = f.at(ix, iy);
        if (!suspect[i]) continue;
        bool worst = true;
        for (int dy = -r; dy <= r; ++dy)
          for (int dx = -r; dx <= r; ++dx) {
            const int jx = ix + dx, jy = iy + dy;
            if ((!dx && !dy) || jx < 0 || jy < 0 || jx >= f.nx || jy >= f.ny) continue;
            const auto j = f.at(jx, jy);
            if (res[j] > res[i] || (res[j] == res[i] && j < i)) worst = false;
          }
        if (worst) out.push_back(i);
      }
    if (out.empty()) return;
    for (auto i : out) f.flag[i] = sp::Flag::kInvalid, f.u[i] = f.v[i] = 0, suspect[i] = 0;
  }
}
}  // namespace

// The fast median tests give exactly the flags of the definition on fields whose
// residuals straddle both thresholds: a sheared flow with noise of the size of
// median_eps (so r_med + eps varies from vector to vector), 3 % spikes and 2 % holes
// (invalid vectors: neighbourhoods of every size from 0 to 24), on grids of odd and
// even widths (groups of four at every offset from the edges).
TEST(MedianTests, FastResidualsGiveTheFlagsOfTheDefinition) {
  const unsigned seed = shakelab::test::test_seed(77);
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.15f);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  std::size_t rejected_total = 0;
  for (int nx : {37, 64, 127}) {
    sp::VectorField f;
    f.resize(nx, 41);
    for (int iy = 0; iy < f.ny; ++iy)
      for (int ix = 0; ix < f.nx; ++ix) {
        const auto i = f.at(ix, iy);
        f.u[i] = 0.05f * iy + noise(rng);
        f.v[i] = 0.5f * std::sin(0.3f * ix) + noise(rng);
        const float p = uni(rng);
        if (p < 0.02f) f.flag[i] = sp::Flag::kInvalid, f.u[i] = f.v[i] = 0;
        else if (p < 0.05f) f.u[i] += 3 * (uni(rng) - 0.5f), f.v[i] -= 2 * uni(rng);
      }
    sp::ValidationOptions opt;
    opt.min_peak_ratio = opt.min_correlation = 0;  // the field has no peaks
    sp::VectorField fast = f, ref = f;
    const std::size_t rejected = sp::detect_outliers(fast, opt, 2);
    reference_pass(ref, 1, opt.median_threshold, opt.median_eps_px);
    reference_pass(ref, opt.cluster_radius, opt.cluster_threshold, opt.median_eps_px);
    std::size_t differ = 0;
    for (std::size_t i = 0; i < f.size(); ++i) differ += fast.flag[i] != ref.flag[i];
    EXPECT_EQ(differ, 0u) << "nx " << nx << ", seed " << seed;
    rejected_total += rejected;
  }
  // The case must exercise the test: spikes and borderline noise rejected.
  EXPECT_GT(rejected_total, 100u) << "seed " << seed;
}
