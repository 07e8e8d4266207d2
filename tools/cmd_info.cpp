// shakelab info MOVIE: what a movie file holds.
#include <cstdio>

#include "common.hpp"
#include "guard.hpp"

namespace shakelab::tools {

void add_info_command(CLI::App& app) {
  auto opt = std::make_shared<InputOptions>();
  auto* cmd = app.add_subcommand("info", "Print frames, size, bit depth, stored rate and duration of a movie");
  cmd->add_option("MOVIE", opt->path, "Video, image sequence (directory or pattern) or HDF5 stack")->required();
  cmd->add_option("--fps", opt->fps, "Recording frame rate (frames/s), to print the real duration")->check(positive_number());
  auto count = std::make_shared<bool>(false);
  cmd->add_flag("--count", *count,
                "Decode every frame and report how many are decodable (differs from the container's count for a "
                "truncated or damaged file)");
  cmd->callback([opt, count] {
    if (*count) opt->allow_truncated = true;  // count what decodes instead of failing at the first bad frame
    const auto src = open_input(*opt);
    const auto& i = src->info();
    std::printf("file:         %s\n", i.path.c_str());
    std::printf("kind:         %s (%s)\n", i.kind.c_str(), i.codec.c_str());
    std::printf("frames:       %lld\n", static_cast<long long>(i.frame_count));
    std::printf("size:         %d x %d px\n", i.width, i.height);
    std::printf("bit depth:    %d\n", i.bit_depth);
    if (i.kind == "image-sequence" && i.frame_count > 1) {
      // Every image is read (up to 5000) so that a folder of mixed sizes or depths is
      // reported here rather than in the middle of an analysis (issue 13).
      if (i.frame_count > 5000) {
        std::printf("image sizes:  not checked (more than 5000 images)\n");
      } else {
        try {
          vision::Frame f;
          while (src->next(f)) {
          }
          std::printf("image sizes:  all %lld images %d x %d px, %d-bit\n", static_cast<long long>(i.frame_count),
                      i.width, i.height, i.bit_depth);
        } catch (const Error& e) {
          std::printf("image sizes:  MIXED: %s\n", e.what());
        }
      }
    }
    if (*count) {
      std::int64_t n = 0;
      std::string stop;
      try {
        vision::Frame f;
        while (src->next(f)) ++n;
      } catch (const Error& e) {
        stop = e.what();
      }
      std::printf("decodable:    %lld frames%s\n", static_cast<long long>(n),
                  n == i.frame_count ? " (as the container says)" : "");
      if (n != i.frame_count)
        std::printf("warning:      the container says %lld frames but %lld decode%s\n",
                    static_cast<long long>(i.frame_count), static_cast<long long>(n),
                    stop.empty() ? " (truncated or damaged file)" : ("; stopped at: " + stop).c_str());
    }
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
