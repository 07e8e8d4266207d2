#pragma once
// The drive-frequency protocol of a temporal-symmetry analysis: the drive frequency
// is the one given (SymmetryOptions::shake_hz > 0), else the one a simulation file
// records (MovieInfo::drive_hz), else estimated from the cell-averaged signals of a
// first pass over the frames (estimate_drive_frequency), after which a second pass
// analyses with it. When no drive is detectable, the first pass is the result
// (every column undetermined, the reason a warning). A caller that measured the drive
// itself during the first pass (the base plate's sine fit with --follow-base,
// docs/base.md) offers it through `measured`: a direct measurement of the plate is
// preferred to the estimate from the bed's signals.
//
// The frame loop itself is the caller's (progress, interruption): `pass` adds the
// frames of a source to an analyser.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/symmetry.hpp"

namespace shakelab::vision {

enum class DriveSource { kGiven, kFromFile, kEstimated, kMeasuredBase, kUnknown };
const char* to_string(DriveSource s);

struct SymmetryRun {
  std::unique_ptr<FrameSource> source;         // the source of the last pass
  std::unique_ptr<SymmetryAnalyzer> analyzer;  // holds the signals (analyzer->signals())
  std::vector<std::int64_t> frame_index;       // source frame of each signal row
  SymmetryResult result;                       // filled by finish_symmetry()
  SymmetryOptions options;                     // as used (shake_hz filled in)
  DriveSource drive_source = DriveSource::kUnknown;
  DriveEstimate drive;   // the estimate, when one was made
  bool complete = true;  // false: a pass was interrupted
};

// One pass: adds every frame of `src` to `a`, appending frame numbers to
// `frame_index`; returns false when interrupted. `label` names the pass
// ("symmetry", "symmetry 1/2 (drive frequency)", "symmetry 2/2").
using SymmetryPass = std::function<bool(FrameSource& src, SymmetryAnalyzer& a, std::vector<std::int64_t>& frame_index,
                                        const std::string& label)>;
// Told when the drive frequency is decided (before the analysing pass).
using DriveNotice = std::function<void(const SymmetryRun&)>;
// Asked after the first pass for a drive the caller measured during it (found =
// false when it has none); its note says how it was measured.
using MeasuredDrive = std::function<DriveEstimate()>;

// A pass with no progress or interruption (library users, tests).
bool plain_symmetry_pass(FrameSource& src, SymmetryAnalyzer& a, std::vector<std::int64_t>& frame_index,
                         const std::string& label);

// Runs the protocol on the sources `open` makes (called once, or twice when the
// drive is estimated). options.fps must be set. An interrupted first pass throws
// shakelab::Interrupted; an interrupted analysing pass gives complete = false.
// Throws shakelab::Error when the range selects no frames ("'<input_name>': the
// frame range selects no frames").
SymmetryRun run_symmetry_protocol(const std::function<std::unique_ptr<FrameSource>()>& open,
                                  const SymmetryOptions& options, const std::string& input_name,
                                  const SymmetryPass& pass = plain_symmetry_pass, const DriveNotice& notice = {},
                                  const MeasuredDrive& measured = {});

}  // namespace shakelab::vision
