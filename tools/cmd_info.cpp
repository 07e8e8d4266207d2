// shakelab info MOVIE: what a movie file holds.
#include <cstdio>

#include "common.hpp"

namespace shakelab::tools {

void add_info_command(CLI::App& app) {
  auto opt = std::make_shared<InputOptions>();
  auto* cmd = app.add_subcommand("info", "Print frames, size, bit depth, stored rate and duration of a movie");
  cmd->add_option("MOVIE", opt->path, "Video, image sequence (directory or pattern) or HDF5 stack")->required();
  cmd->add_option("--fps", opt->fps, "Recording frame rate (frames/s), to print the real duration");
  cmd->callback([opt] {
    const auto src = open_input(*opt);
    const auto& i = src->info();
    std::printf("file:         %s\n", i.path.c_str());
    std::printf("kind:         %s (%s)\n", i.kind.c_str(), i.codec.c_str());
    std::printf("frames:       %lld\n", static_cast<long long>(i.frame_count));
    std::printf("size:         %d x %d px\n", i.width, i.height);
    std::printf("bit depth:    %d\n", i.bit_depth);
    if (i.stored_fps > 0) {
      std::printf("stored rate:  %.6g frames/s (duration at that rate %.4g s)\n", i.stored_fps,
                  i.frame_count / i.stored_fps);
    } else {
      std::printf("stored rate:  none\n");
    }
    if (opt->fps > 0)
      std::printf("recording:    %.6g frames/s given, duration %.6g s\n", opt->fps, i.frame_count / opt->fps);
    else if (i.stored_fps > 0 && i.kind != "simulation")  // a simulation stores its true snapshot rate
      std::printf("note:         high-speed files usually store a playback rate; give --fps to the analysis commands\n");
  });
}

}  // namespace shakelab::tools
