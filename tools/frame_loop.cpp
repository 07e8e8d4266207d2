#include "frame_loop.hpp"

#include <cstdio>

#include "shakelab/vision/error.hpp"
#include "shakelab/tools/interrupt.hpp"
#include "shakelab/tools/progress.hpp"

namespace shakelab::tools {

LoopResult run_loop(const LoopOptions& opt, const std::function<bool()>& step) {
  Progress bar(opt.label, opt.total, opt.unit, opt.quiet);
  LoopResult r;
  try {
    while (step()) {
      bar.update(++r.items);
      throw_if_interrupted();
    }
  } catch (const Interrupted&) {
    r.complete = false;
  }
  bar.finish();
  return r;
}

LoopResult for_each_frame(vision::FrameSource& src, const LoopOptions& opt,
                          const std::function<bool(const vision::Frame&)>& body) {
  vision::Frame f;
  bool stop = false;
  LoopResult r = run_loop(opt, [&] {
    if (stop || !src.next(f)) return false;
    stop = !body(f);
    return true;
  });
  return r;
}

void require_frames(std::int64_t frames, const std::string& path) {
  if (frames == 0) throw Error("'" + path + "': the frame range selects no frames");
}

void commit_or_keep(vision::OutputFile& out, const LoopResult& r, const std::string& label, const std::string& unit) {
  if (r.complete) {
    out.commit();
    return;
  }
  out.keep_partial();
  std::fprintf(stderr, "%s: interrupted after %lld %s; kept as %s (attribute complete=0)\n", label.c_str(),
               static_cast<long long>(r.items), unit.c_str(), out.temp_path().c_str());
  throw Interrupted();
}

}  // namespace shakelab::tools
