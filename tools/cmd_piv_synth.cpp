// shakelab piv-synth -o NAME: synthetic PIV image pairs (or short movies) under a
// known displacement field, with the exact field as a PIV-format HDF5 file, for
// testing and for measuring the errors of `shakelab piv` (see piv-eval).
#include <cstdio>
#include <filesystem>
#include <opencv2/core.hpp>

#include "common.hpp"
#include "guard.hpp"
#include "shakelab/piv/field_io.hpp"
#include "shakelab/piv/synthetic_flow.hpp"
#include "shakelab/vision/frame_sink.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/tools/plot.hpp"

namespace shakelab::tools {
namespace {

struct SynthOpts {
  std::string output, flow = "uniform";
  std::string movie;  // --h5 FILE.h5: the frames also as one HDF5 stack
  piv::FlowOptions f;
  piv::ParticleOptions p;
  int frames = 2;
  int truth_step_px = 2;
};

cv::Mat to_mat(const vision::Image<std::uint16_t>& img, int bit_depth) {
  cv::Mat m(img.height(), img.width(), bit_depth > 8 ? CV_16UC1 : CV_8UC1);
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x) {
      if (bit_depth > 8)
        m.at<std::uint16_t>(y, x) = img(x, y);
      else
        m.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(img(x, y));
    }
  return m;
}

void run_synth(SynthOpts& o) {
  if (o.output.empty()) throw Error("-o/--output NAME is required (files NAME_a.png, NAME_b.png, NAME_truth.h5)");
  o.f.kind = piv::parse_flow_kind(o.flow, "--flow");
  o.f.validate();
  o.p.validate();
  if (o.truth_step_px < 1) throw Error("--truth-step-px: expected >= 1 px");
  if (!o.movie.empty()) {
    const auto ext = std::filesystem::path(o.movie).extension().string();
    if (ext != ".h5" && ext != ".hdf5")
      throw Error("--h5 '" + o.movie + "': expected an HDF5 stack name ending in .h5");
    if (o.p.bit_depth > 8)
      throw Error("--h5 '" + o.movie + "': an HDF5 stack holds 8-bit frames, but --bit-depth is " +
                  std::to_string(o.p.bit_depth));
  }
  // All frames are rendered in memory (float accumulation + 16-bit image: 6 bytes
  // per pixel and frame) before the PNGs are written.
  const std::string size = "--width " + std::to_string(o.p.width_px) + " --height " + std::to_string(o.p.height_px) +
                           " --frames " + std::to_string(o.frames);
  const double px = static_cast<double>(o.p.width_px) * static_cast<double>(o.p.height_px);
  require_memory(size, 6.0 * px * o.frames);
  require_disk(size, o.output, movie_bytes_lower_bound(o.p.width_px, o.p.height_px, o.frames, o.p.bit_depth > 8 ? 2 : 1));
  const auto frames = piv::render_frames(o.f, o.p, o.frames);
  std::vector<std::string> written;
  if (o.frames == 2) {
    written = {side_output_path("piv-synth", "frame-a", o.output), side_output_path("piv-synth", "frame-b", o.output)};
  } else {
    for (int k = 0; k < o.frames; ++k) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "_%04d.png", k);
      written.push_back(o.output + buf);
    }
  }
  for (std::size_t k = 0; k < frames.size(); ++k) write_frame_png(written[k], to_mat(frames[k], o.p.bit_depth));
  if (!o.movie.empty()) {
    // The same 8-bit pixels as the PNGs, as /frames [frames, height, width] uint8
    // (the stack `shakelab piv movie.h5` reads; no frame rate: none is known).
    auto sink = vision::open_frame_sink(o.movie, o.p.width_px, o.p.height_px, 0.0, {command_line(), "", 0.0});
    std::vector<std::uint8_t> px(static_cast<std::size_t>(o.p.width_px) * static_cast<std::size_t>(o.p.height_px));
    for (const auto& f : frames) {
      for (int y = 0; y < f.height(); ++y)
        for (int x = 0; x < f.width(); ++x)
          px[static_cast<std::size_t>(y) * f.width() + x] = static_cast<std::uint8_t>(f(x, y));
      sink->write(vision::ImageView<std::uint8_t>(px.data(), f.width(), f.height(), f.width()));
    }
    sink->commit();
  }
  const auto truth = piv::truth_field(o.f, o.p.width_px, o.p.height_px, o.truth_step_px);
  const std::string h5path = side_output_path("piv-synth", "truth", o.output);
  vision::OutputFile out(h5path);
  {
    vision::H5Writer h5(out.temp_path().string());
    h5.write_provenance({command_line(), "", 0.0});
    piv::write_field(h5, truth, {{"truth", std::int64_t{1}},
                          {"flow", std::string(piv::to_string(o.f.kind))},
                          {"u_px", o.f.u_px},
                          {"v_px", o.f.v_px},
                          {"shear_per_frame", o.f.shear_per_frame},
                          {"omega_rad", o.f.omega_rad},
                          {"vortex_peak_px", o.f.vortex_peak_px},
                          {"vortex_core_px", o.f.vortex_core_px},
                          {"rolls", std::int64_t{o.f.rolls}},
                          {"roll_amplitude_px", o.f.roll_amplitude_px},
                          {"width_px", std::int64_t{o.p.width_px}},
                          {"height_px", std::int64_t{o.p.height_px}},
                          {"particle_diameter_px", o.p.diameter_px},
                          {"density_per_px2", o.p.density_per_px2},
                          {"noise_sigma", o.p.noise_sigma},
                          {"loss_fraction", o.p.loss_fraction},
                          {"bit_depth", std::int64_t{o.p.bit_depth}},
                          {"granular", std::int64_t{o.p.granular ? 1 : 0}},
                          {"seed", static_cast<std::int64_t>(o.p.seed)},
                          {"axes", std::string("x right, y down; u, v in px/frame; truth at grid points")},
                          {"convention", std::string("particle at mid-point p appears at p - d(p)/2 in A, p + d(p)/2 in B")}});
    h5.close();
  }
  out.commit();
  std::fprintf(stderr, "piv-synth: %s flow, %dx%d px, %zu frames -> %s ... %s, %s\n", piv::to_string(o.f.kind),
               o.p.width_px, o.p.height_px, frames.size(), written.front().c_str(), written.back().c_str(),
               h5path.c_str());
  if (!o.movie.empty()) std::fprintf(stderr, "piv-synth: the same %zu frames -> %s\n", frames.size(), o.movie.c_str());
}

}  // namespace

void add_piv_synth_command(CLI::App& app) {
  auto o = std::make_shared<SynthOpts>();
  auto* cmd = app.add_subcommand("piv-synth",
                                 "Synthetic PIV images under a known displacement field (uniform, shear, rotation,\n"
                                 "Lamb-Oseen vortex, convection rolls; particles or dense granular disks) and the truth");
  cmd->add_option("-o,--output", o->output, "Output name: writes NAME_a.png, NAME_b.png (or NAME_%04d.png) and NAME_truth.h5")
      ->required();
  cmd->add_option("--flow", o->flow, "uniform, shear, rotation, lamb-oseen or rolls")->capture_default_str();
  cmd->add_option("--u", o->f.u_px, "uniform: displacement along x (right), px/frame")->capture_default_str();
  cmd->add_option("--v", o->f.v_px, "uniform: displacement along y (down), px/frame")->capture_default_str();
  cmd->add_option("--shear", o->f.shear_per_frame, "shear: du/dy in px/frame per px (u = shear (y - H/2))")->capture_default_str();
  cmd->add_option("--omega", o->f.omega_rad, "rotation: rad/frame about the centre, clockwise on screen")->capture_default_str();
  cmd->add_option("--vortex-peak-px", o->f.vortex_peak_px, "lamb-oseen: peak displacement, px/frame")->capture_default_str();
  cmd->add_option("--core-px", o->f.vortex_core_px, "lamb-oseen: radius of the peak, px")->capture_default_str();
  cmd->add_option("--rolls", o->f.rolls, "rolls: number of counter-rotating cells across the width")->capture_default_str();
  cmd->add_option("--roll-amplitude-px", o->f.roll_amplitude_px, "rolls: largest displacement, px/frame")->capture_default_str();
  cmd->add_option("--width", o->p.width_px, "Image width, px")->capture_default_str();
  cmd->add_option("--height", o->p.height_px, "Image height, px")->capture_default_str();
  cmd->add_option("--diameter-px", o->p.diameter_px, "Particle-image diameter (e^-2), px")->capture_default_str();
  cmd->add_option("--density", o->p.density_per_px2, "Seeding, particles per px^2")->capture_default_str();
  cmd->add_option("--intensity-spread", o->p.intensity_spread, "Peak intensities uniform in [1 - spread, 1] x peak")
      ->capture_default_str();
  cmd->add_option("--peak-level", o->p.peak_level, "Particle peak intensity, fraction of full scale")->capture_default_str();
  cmd->add_option("--noise", o->p.noise_sigma, "Gaussian noise s.d., fraction of full scale")->capture_default_str();
  cmd->add_option("--loss", o->p.loss_fraction, "Fraction of particles visible in one frame only (out-of-plane loss)")
      ->capture_default_str();
  cmd->add_option("--bit-depth", o->p.bit_depth, "Bits per pixel (PNG is 16-bit above 8)")->capture_default_str();
  cmd->add_option("--seed", o->p.seed, "Random seed")->capture_default_str();
  cmd->add_flag("--granular", o->p.granular, "Dense packed disks (glass/steel balls) instead of particle images");
  cmd->add_option("--disk-diameter-px", o->p.disk_diameter_px, "granular: disk diameter, px")->capture_default_str();
  cmd->add_option("--frames", o->frames, "Frames to write (2 = one pair; more: a movie with straight pathlines)")
      ->capture_default_str();
  cmd->add_option("--truth-step-px", o->truth_step_px, "Grid spacing of the truth field, px")->capture_default_str();
  cmd->add_option("--h5", o->movie,
                  "Also write the frames as one HDF5 stack FILE.h5 (/frames, uint8: the PNGs' pixels; 8-bit only)");
  cmd->callback([o] { run_synth(*o); });
}

}  // namespace shakelab::tools
