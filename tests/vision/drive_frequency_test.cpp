// The drive-frequency protocol of the symmetry analysis (run_symmetry_protocol):
// given, recorded in the file, or estimated in a first pass
// (estimate_drive_frequency) and analysed in a second.
#include "shakelab/vision/drive_frequency.hpp"

#include <gtest/gtest.h>

#include "memory_source.hpp"
#include "moving_base.hpp"
#include "shakelab/vision/error.hpp"

namespace shakelab::vision {
namespace {

constexpr double kFps = 1000, kDriveHz = 27.3;

struct Opener {
  int opens = 0;
  double recorded_hz = 0;
  int frames = 450;  // 12.3 periods: just above the 10 the analysis requires
  std::unique_ptr<FrameSource> operator()() {
    ++opens;
    return std::make_unique<test::MemorySource>(test::moving_base(frames, kFps, kDriveHz, 3.0, 0.4, 32, 80), kFps,
                                                recorded_hz);
  }
};

SymmetryOptions options() {
  SymmetryOptions so;
  so.fps = kFps;
  so.column_px = 8;
  return so;
}

TEST(DriveFrequency, EstimatedFromABouncingBaseInAFirstPass) {
  Opener op;
  const SymmetryRun run = run_symmetry_protocol(std::ref(op), options(), "bed");
  EXPECT_EQ(run.drive_source, DriveSource::kEstimated);
  EXPECT_TRUE(run.drive.found) << run.drive.note;
  // 12.3 periods: one bin is f/12.3 (8 %); the interpolated peak lies well within
  // a tenth of a bin of the truth for a clean sine.
  EXPECT_NEAR(run.result.shake_hz, kDriveHz, 0.01 * kDriveHz);
  EXPECT_TRUE(run.result.shake_hz_estimated);
  EXPECT_EQ(op.opens, 2);  // the analysing pass reads a fresh source
  EXPECT_EQ(run.frame_index.size(), 450u);
  EXPECT_TRUE(run.complete);
}

TEST(DriveFrequency, RecordedOrGivenFrequencyNeedsOnePass) {
  Opener op;
  op.recorded_hz = kDriveHz;
  int notices = 0;
  const SymmetryRun run = run_symmetry_protocol(std::ref(op), options(), "sim", plain_symmetry_pass,
                                                [&](const SymmetryRun&) { ++notices; });
  EXPECT_EQ(run.drive_source, DriveSource::kFromFile);
  EXPECT_EQ(run.options.shake_hz, kDriveHz);
  EXPECT_EQ(op.opens, 1);
  EXPECT_EQ(notices, 1);

  Opener given;
  given.recorded_hz = 50;  // ignored: the option wins
  SymmetryOptions so = options();
  so.shake_hz = kDriveHz;
  const SymmetryRun g = run_symmetry_protocol(std::ref(given), so, "movie");
  EXPECT_EQ(g.drive_source, DriveSource::kGiven);
  EXPECT_EQ(g.result.shake_hz, kDriveHz);
  EXPECT_EQ(given.opens, 1);
}

TEST(DriveFrequency, NoFramesNamesTheInput) {
  Opener op;
  SymmetryOptions so = options();
  so.shake_hz = kDriveHz;
  // A pass that reads nothing (as a frame range past every frame would).
  const SymmetryPass nothing = [](FrameSource&, SymmetryAnalyzer&, std::vector<std::int64_t>& index,
                                  const std::string&) {
    index.clear();
    return true;
  };
  try {
    run_symmetry_protocol(std::ref(op), so, "empty.mkv", nothing);
    FAIL() << "analysed no frames";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'empty.mkv': the frame range selects no frames"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace shakelab::vision
