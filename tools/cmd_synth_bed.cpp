// shakelab synth-bed -o movie.mkv: a kinematic synthetic movie of a vibrated cell
// (period-2 wave beside a gas) with known motion, for demos and tests.
#include <cstdio>

#include "common.hpp"
#include "guard.hpp"
#include "shakelab/vision/frame_sink.hpp"
#include "shakelab/tools/interrupt.hpp"
#include "shakelab/tools/progress.hpp"
#include "shakelab/vision/synthetic.hpp"

namespace shakelab::tools {

void add_synth_bed_command(CLI::App& app) {
  struct Opts {
    vision::SyntheticBedOptions bed;
    std::string output;
    std::int64_t frames = 200;
    bool quiet = false;
  };
  auto o = std::make_shared<Opts>();
  auto* cmd = app.add_subcommand(
      "synth-bed",
      "Render a kinematic synthetic movie: period-2 standing wave (right) beside a gas (left)\n"
      "on a sinusoidally moving base. Known truth for demos and tests; not physics (see simulate)");
  cmd->add_option("-o,--output", o->output, "Output movie (.mkv/.avi FFV1, .h5 stack, or PNG pattern)")->required();
  cmd->add_option("--frames", o->frames, "Number of frames")->capture_default_str()->check(CLI::Range(1, 1000000));
  cmd->add_option("--width", o->bed.width_px, "Frame width in px")->capture_default_str()->check(CLI::Range(32, 8192));
  cmd->add_option("--height", o->bed.height_px, "Frame height in px")->capture_default_str()->check(CLI::Range(32, 8192));
  cmd->add_option("--diameter-px", o->bed.diameter_px, "Particle diameter in px")->capture_default_str()->check(CLI::Range(2.0, 100.0));
  cmd->add_option("--fps", o->bed.fps, "Camera frame rate (frames/s)")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--shake-hz", o->bed.shake_hz, "Drive frequency f (Hz)")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--amplitude-px", o->bed.amplitude_px, "Base amplitude A (px)")->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_option("--base-row", o->bed.base_rest_row, "Base row at phase 0")->capture_default_str();
  cmd->add_option("--wave-fraction", o->bed.wave_fraction, "Fraction of the width (right) with the period-2 wave")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--layers", o->bed.bed_layers, "Bed depth in diameters")->capture_default_str();
  cmd->add_option("--gas", o->bed.gas_particles, "Particles in the gas part")->capture_default_str()->check(CLI::Range(0, 1000000));
  cmd->add_option("--noise", o->bed.noise_sigma, "Sensor noise sigma (grey levels)")->capture_default_str();
  cmd->add_option("--seed", o->bed.seed, "Random seed")->capture_default_str();
  cmd->add_flag("-q,--quiet", o->quiet, "No progress bar");
  cmd->callback([o] {
    if (o->bed.base_rest_row + o->bed.amplitude_px >= o->bed.height_px || o->bed.base_rest_row - o->bed.amplitude_px < 0)
      throw Error("--base-row " + std::to_string(o->bed.base_rest_row) + " with --amplitude-px " +
                  std::to_string(o->bed.amplitude_px) + ": the base leaves the " + std::to_string(o->bed.height_px) +
                  " px frame");
    // Before the bed is built (seconds for a large frame).
    require_disk("--width " + std::to_string(o->bed.width_px) + " --height " + std::to_string(o->bed.height_px) +
                     " --frames " + std::to_string(o->frames),
                 o->output, movie_bytes_lower_bound(o->bed.width_px, o->bed.height_px, static_cast<double>(o->frames), 1));
    vision::SyntheticBed bed(o->bed);
    auto sink = vision::open_frame_sink(o->output, o->bed.width_px, o->bed.height_px, o->bed.fps,
                                        {command_line(), "", o->bed.fps});
    Progress bar("synth-bed", o->frames, "frames", o->quiet);
    vision::Image<std::uint8_t> img;
    for (std::int64_t i = 0; i < o->frames; ++i) {
      bed.render(i, img);
      sink->write(img.view());
      bar.update(i + 1);
      throw_if_interrupted();
    }
    bar.finish();
    sink->commit();
    std::fprintf(stderr, "synth-bed: %lld frames %dx%d at %.6g frames/s, f = %.6g Hz -> %s\n",
                 static_cast<long long>(o->frames), o->bed.width_px, o->bed.height_px, o->bed.fps, o->bed.shake_hz,
                 o->output.c_str());
  });
}

}  // namespace shakelab::tools
