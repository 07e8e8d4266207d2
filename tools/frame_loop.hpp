#pragma once
// The loop every command runs over its input, written once: a progress bar, an
// interrupt check after each item, and what happens to the output at the end
// (commit, or keep the .partial file after an interruption).
#include <cstdint>
#include <functional>
#include <string>

#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/output_file.hpp"

namespace shakelab::tools {

struct LoopOptions {
  std::string label;       // progress label, e.g. "profile"
  std::int64_t total = 0;  // items expected (<= 0: unknown)
  std::string unit = "frames";
  bool quiet = false;
};

struct LoopResult {
  std::int64_t items = 0;  // items done
  bool complete = true;    // false: stopped by an interrupt (SIGINT/SIGTERM)
};

// Calls step() until it returns false (no more items), with a progress bar and an
// interrupt check after each item. An interrupt ends the loop with complete =
// false; every other exception propagates.
LoopResult run_loop(const LoopOptions& opt, const std::function<bool()>& step);

// run_loop over the frames of `src`: body(frame) per frame; body returns false to
// stop early (the loop still counts as complete).
LoopResult for_each_frame(vision::FrameSource& src, const LoopOptions& opt,
                          const std::function<bool(const vision::Frame&)>& body);

// Throws "'<path>': the frame range selects no frames" when nothing was read.
void require_frames(std::int64_t frames, const std::string& path);

// The end of a run: commit the output, or, after an interruption, keep it as
// .partial, say so ("<label>: interrupted after N <unit>; kept as P (attribute
// complete=0)") and throw Interrupted.
void commit_or_keep(vision::OutputFile& out, const LoopResult& r, const std::string& label, const std::string& unit);

}  // namespace shakelab::tools
