#include "shakelab/vision/drive_frequency.hpp"

#include "shakelab/vision/error.hpp"

namespace shakelab::vision {

const char* to_string(DriveSource s) {
  switch (s) {
    case DriveSource::kGiven: return "given";
    case DriveSource::kFromFile: return "from the file";
    case DriveSource::kEstimated: return "estimated";
    case DriveSource::kMeasuredBase: return "measured from the base plate";
    case DriveSource::kUnknown: return "unknown";
  }
  return "?";
}

bool plain_symmetry_pass(FrameSource& src, SymmetryAnalyzer& a, std::vector<std::int64_t>& frame_index,
                         const std::string&) {
  Frame f;
  frame_index.clear();
  while (src.next(f)) {
    a.add(f.pixels.view(), f.bit_depth);
    frame_index.push_back(f.index);
  }
  return true;
}

SymmetryRun run_symmetry_protocol(const std::function<std::unique_ptr<FrameSource>()>& open,
                                  const SymmetryOptions& options, const std::string& input_name,
                                  const SymmetryPass& pass, const DriveNotice& notice,
                                  const MeasuredDrive& measured) {
  SymmetryRun run;
  run.options = options;
  SymmetryOptions& so = run.options;
  run.source = open();
  if (so.shake_hz > 0) {
    run.drive_source = DriveSource::kGiven;
  } else if (run.source->info().drive_hz > 0) {
    // Simulation files record their drive frequency: no need to estimate it.
    so.shake_hz = run.source->info().drive_hz;
    run.drive_source = DriveSource::kFromFile;
    if (notice) notice(run);
  } else {
    // Pass 1: signals only, then the drive frequency from them.
    run.analyzer = std::make_unique<SymmetryAnalyzer>(so, run.source->width(), run.source->height());
    if (!pass(*run.source, *run.analyzer, run.frame_index, "symmetry 1/2 (drive frequency)")) throw Interrupted();
    run.drive = estimate_drive_frequency(run.analyzer->signals(), so.fps, so);
    run.drive_source = DriveSource::kEstimated;
    if (measured) {
      DriveEstimate m = measured();
      if (m.found && m.shake_hz > 0) {
        // Keep the signals' estimate in the note: a disagreement is worth seeing.
        m.note += run.drive.found ? "; the bed's signals gave " + std::to_string(run.drive.shake_hz) + " Hz"
                                  : "; the bed's signals gave none (" + run.drive.note + ")";
        run.drive = m;
        run.drive_source = DriveSource::kMeasuredBase;
      }
    }
    if (run.drive.found) {
      so.shake_hz = run.drive.shake_hz;
      if (notice) notice(run);
      run.source = open();
      run.analyzer.reset();
    } else {
      run.drive_source = DriveSource::kUnknown;
    }
  }
  if (!run.analyzer) {
    run.analyzer = std::make_unique<SymmetryAnalyzer>(so, run.source->width(), run.source->height());
    run.complete = pass(*run.source, *run.analyzer, run.frame_index,
                        run.drive_source == DriveSource::kEstimated || run.drive_source == DriveSource::kMeasuredBase
                            ? "symmetry 2/2"
                            : "symmetry");
  }
  if (run.analyzer->frames() == 0) throw Error("'" + input_name + "': the frame range selects no frames");
  run.result = run.analyzer->finish();
  if (run.drive_source == DriveSource::kEstimated || run.drive_source == DriveSource::kMeasuredBase) {
    run.result.shake_hz_estimated = true;
    run.result.shake_hz_from_base = run.drive_source == DriveSource::kMeasuredBase;
    run.result.drive = run.drive;
  }
  return run;
}

}  // namespace shakelab::vision
