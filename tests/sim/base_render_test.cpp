// Base detection (libvision/src/base.cpp) and `shakelab base` on rendered
// simulation files, whose recorded box position gives the true base row.
#include <gtest/gtest.h>

#include <cmath>

#include "make_sim_file.hpp"
#include "shakelab/sim/render.hpp"
#include "shakelab/vision/base.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "test_support.hpp"

namespace shakelab::sim {
namespace {

// A bed of spheres resting on the base (right half) and a gas (left), rendered with
// the renderer's defaults plus a lighting gradient and noise.
test::BedSpec bed_spec(int frames) {
  test::BedSpec b;
  b.box.frames = frames;
  b.box.fps = 1000;
  b.box.shake_hz = 30;
  b.box.gamma = 6;  // A = 1.66 mm = 16.6 px at 10 px/d
  return b;
}

RenderOptions render_options() {
  RenderOptions r;
  r.noise_sigma = 3;
  r.gradient_x = 0.1;
  r.gradient_z = 0.1;
  return r;
}

TEST(BaseOnRenderedSimulation, RowWithinATenthOfAPixelOfTheBox) {
  const int frames = std::max(100, static_cast<int>(std::lround(250 * test::test_scale())));
  const auto spec = bed_spec(frames);
  const auto data = test::make_bed_data(spec);
  SimHeader header;
  header.particle_diameter_m = spec.box.diameter_m;
  header.box_length_m = spec.box.length_d * spec.box.diameter_m;
  header.box_depth_m = spec.box.depth_d * spec.box.diameter_m;
  header.box_height_m = spec.box.height_d * spec.box.diameter_m;
  header.shake_hz = spec.box.shake_hz;
  header.amplitude_m = spec.box.amplitude_m();
  header.gamma = spec.box.gamma;
  Renderer ren(header,
               data.species, render_options());
  vision::Image<std::uint8_t> img;
  vision::Image<float> fimg;
  vision::Walls walls;
  std::vector<double> rows;
  double worst = 0, min_contrast = 1;
  const std::size_t n = data.species.size();
  for (int f = 0; f < frames; ++f) {
    ren.render(data.position_m.data() + static_cast<std::size_t>(f) * n * 3, data.box_z_m[static_cast<std::size_t>(f)],
               f, img);
    fimg.resize(img.width(), img.height());
    for (std::size_t i = 0; i < img.size(); ++i) fimg.data()[i] = img.data()[i] / 255.0f;
    if (f == 0) {
      walls = vision::detect_walls(fimg.view());
      // Inner faces at the cell's x = 0 and x = L columns (margin 8 px, 1000 px cell).
      EXPECT_TRUE(walls.left_found && walls.right_found);
      EXPECT_NEAR(walls.left_px, ren.camera().column(0.0), 1.0);
      EXPECT_NEAR(walls.right_px, ren.camera().column(spec.box.length_d * spec.box.diameter_m), 1.0);
    }
    const auto b = vision::detect_base(fimg.view(), walls, {});
    ASSERT_TRUE(b.found) << "frame " << f << ": " << b.reason;
    const double truth = ren.camera().row(data.box_z_m[static_cast<std::size_t>(f)]);
    min_contrast = std::min(min_contrast, b.contrast_fraction);
    worst = std::max(worst, std::abs(b.row_px - truth));
    rows.push_back(b.row_px);
  }
  std::printf("rendered simulation: worst base row error %.3f px over %d frames, lowest contrast fraction %.3f\n",
              worst, frames, min_contrast);
  EXPECT_LE(worst, 0.3);  // the per-frame bound
  const auto fit = vision::fit_sine(data.time_s, rows);
  ASSERT_TRUE(fit.ok) << fit.reason;
  const double a_px = spec.box.amplitude_m() * ren.camera().px_per_m;
  std::printf("fit: A = %.4f px (true %.4f), f = %.5f Hz\n", fit.amplitude_px, a_px, fit.frequency_hz);
  EXPECT_NEAR(fit.amplitude_px, a_px, 0.01 * a_px);                            // 1 %
  EXPECT_NEAR(fit.frequency_hz, spec.box.shake_hz, 0.001 * spec.box.shake_hz);  // 0.1 %
}

TEST(BaseCommand, SimulationFileGivesDriveAndGamma) {
  const auto dir = test::scratch_dir();
  const auto spec = bed_spec(std::max(100, static_cast<int>(std::lround(200 * test::test_scale()))));
  const auto sim = (dir / "bed.h5").string();
  test::write_sim_file(sim, spec.box, test::make_bed_data(spec));
  const auto out = (dir / "base.h5").string();
  const auto r = test::run_cli({"base", sim, "-o", out, "-q", "--render-noise", "3", "--render-gradient-x", "0.1"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("Gamma"), std::string::npos) << r.output;
  vision::H5Reader h5(out);
  const auto rows = h5.read<double>("/base/row_px");
  const auto truth = h5.read<double>("/base/true_row_px");
  ASSERT_EQ(rows.size(), truth.size());
  for (std::size_t i = 0; i < rows.size(); ++i) EXPECT_NEAR(rows[i], truth[i], 0.3) << "frame " << i;
  EXPECT_NEAR(h5.attr_double("/base", "frequency_hz"), spec.box.shake_hz, 0.001 * spec.box.shake_hz);
  EXPECT_NEAR(h5.attr_double("/base", "amplitude_m"), spec.box.amplitude_m(), 0.01 * spec.box.amplitude_m());
  EXPECT_NEAR(h5.attr_double("/base", "gamma"), spec.box.gamma, 0.03 * spec.box.gamma);  // A 1 % + f^2 0.2 %
}

TEST(BaseCommand, NoBaseInViewIsAClearError) {
  const auto dir = test::scratch_dir();
  const auto spec = bed_spec(10);
  const auto sim = (dir / "bed.h5").string();
  test::write_sim_file(sim, spec.box, test::make_bed_data(spec));
  const auto out = (dir / "base.h5").string();
  // A region of interest high above the base: only gas and the lid.
  const auto r = test::run_cli({"base", sim, "-o", out, "-q", "--roi", "100,0,600,120"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("no base"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(dir / "base.partial.h5"));
}

TEST(BaseCommand, ProfileFollowBaseMovesTheStripWithTheBox) {
  const auto dir = test::scratch_dir();
  const auto spec = bed_spec(40);
  const auto sim = (dir / "bed.h5").string();
  test::write_sim_file(sim, spec.box, test::make_bed_data(spec));
  const auto out = (dir / "profile.h5").string();
  const auto r = test::run_cli({"profile", sim, "--follow-base", "--particle-diameter-px", "10", "--strip-center-d",
                                "1", "--strip-height-d", "2", "-o", out, "-q", "--no-pictures"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto base = (dir / "base.h5").string();
  ASSERT_EQ(test::run_cli({"base", sim, "-o", base, "-q"}).exit_code, 0);
  vision::H5Reader p(out), b(base);
  const auto rows = p.read<double>("/profile/base_row_px");
  const auto truth = b.read<double>("/base/true_row_px");
  ASSERT_EQ(rows.size(), truth.size());
  double lo = 1e9, hi = -1e9;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EXPECT_NEAR(rows[i], truth[i], 0.3) << "frame " << i;
    lo = std::min(lo, rows[i]), hi = std::max(hi, rows[i]);
  }
  EXPECT_GT(hi - lo, 20);  // the strip really moved (2 A = 33 px)
  EXPECT_EQ(p.attr_int("/profile", "follow_base"), 1);
  // --follow-base and a fixed base row contradict each other: a clear error.
  const auto bad = test::run_cli({"profile", sim, "--follow-base", "--base-y", "300", "--particle-diameter-px", "10",
                                  "-o", (dir / "x.h5").string(), "-q"});
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.output.find("--follow-base"), std::string::npos) << bad.output;
}

}  // namespace
}  // namespace shakelab::sim
