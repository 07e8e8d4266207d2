// End-to-end tests: run the shakelab binary on small movies made here and check
// the files it writes (and, for bad input, that it writes none).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <csignal>
#include <sys/wait.h>
#include <unistd.h>

#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/profile.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
namespace sv = shakelab::vision;
using shakelab::test::list_dir;
using shakelab::test::run_cli;
using shakelab::test::scratch_dir;

namespace {

fs::path make_bed(const fs::path& dir, const std::string& name = "bed.mkv", int frames = 40) {
  const auto path = dir / name;
  const auto r = run_cli({"synth-bed", "-o", path.string(), "--frames", std::to_string(frames), "--width", "128",
                          "--height", "96", "--diameter-px", "4", "--base-row", "80", "--amplitude-px", "6",
                          "--gas", "20", "-q"});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return path;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// Expect a failed run: non-zero exit, a one-line message containing `culprit`, and
// no file left in `dir` other than `keep`.
void expect_clean_failure(const shakelab::test::CommandResult& r, const std::string& culprit, const fs::path& dir,
                          const std::vector<std::string>& keep) {
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "error")) << r.output;
  EXPECT_TRUE(contains(r.output, culprit)) << "message should name '" << culprit << "': " << r.output;
  EXPECT_EQ(list_dir(dir), keep) << r.output;
}

}  // namespace

TEST(Cli, HelpForEveryCommand) {
  for (const char* cmd : {"info", "binarize", "profile", "synth-bed"}) {
    const auto r = run_cli({cmd, "--help"});
    EXPECT_EQ(r.exit_code, 0) << cmd;
    EXPECT_TRUE(contains(r.output, "--")) << r.output;
  }
  const auto r = run_cli({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_TRUE(contains(r.output, "profile"));
}

TEST(Cli, InfoPrintsFramesSizeDepthRateDuration) {
  const auto dir = scratch_dir();
  const auto bed = make_bed(dir);
  const auto r = run_cli({"info", bed.string(), "--fps", "2000"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "frames:       40")) << r.output;
  EXPECT_TRUE(contains(r.output, "128 x 96 px")) << r.output;
  EXPECT_TRUE(contains(r.output, "bit depth:    8")) << r.output;
  EXPECT_TRUE(contains(r.output, "1000 frames/s")) << r.output;  // stored rate
  EXPECT_TRUE(contains(r.output, "duration 0.02 s")) << r.output;  // 40 frames at 2000 fps
}

TEST(Cli, ProfileWritesHdf5MatchingADirectComputation) {
  const auto dir = scratch_dir();
  const auto bed = make_bed(dir);
  const auto out = dir / "prof.h5";
  const auto r = run_cli({"profile", bed.string(), "--strip-y", "60:70", "--fps", "1000", "-o", out.string(), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* f : {"prof.h5", "prof_mean.csv", "prof_mean.png", "prof_spacetime.png"})
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  sv::H5Reader h(out.string());
  std::vector<hsize_t> dims;
  const auto I = h.read<float>("/profile/intensity", &dims);
  ASSERT_EQ(dims, (std::vector<hsize_t>{40, 128}));
  const auto mean = h.read<float>("/profile/mean");
  const auto x = h.read<float>("/profile/x_px");
  EXPECT_FLOAT_EQ(x[0], 0.5f);
  EXPECT_EQ(h.attr_int("/profile", "strip_row_begin"), 60);
  EXPECT_EQ(h.attr_int("/profile", "strip_row_end"), 70);
  EXPECT_EQ(h.attr_int("/profile", "complete"), 1);
  EXPECT_DOUBLE_EQ(h.attr_double("/", "source_fps"), 1000.0);
  EXPECT_TRUE(contains(h.attr_string("/", "command_line"), "--strip-y"));
  EXPECT_TRUE(contains(h.attr_string("/", "source_file"), "bed.mkv"));
  EXPECT_FALSE(h.attr_string("/", "shakelab_version").empty());
  // Recompute frame by frame through the library: the stored rows must match
  // exactly (same integer sums, same float scaling), and the mean to float
  // rounding of a 40-term average (1e-6 relative).
  auto src = sv::open_movie(bed.string());
  sv::Frame f;
  std::vector<float> row(128);
  std::vector<double> acc(128, 0.0);
  int k = 0;
  while (src->next(f)) {
    sv::strip_profile(f.pixels.view(), {60, 70}, 1.0f / 255.0f, row.data());
    for (int i = 0; i < 128; ++i) {
      ASSERT_FLOAT_EQ(I[static_cast<std::size_t>(k) * 128 + i], row[i]);
      acc[i] += row[i];
    }
    ++k;
  }
  for (int i = 0; i < 128; ++i) EXPECT_NEAR(mean[i], acc[i] / 40.0, 1e-6);
}

TEST(Cli, ProfileInDiametersAndOverlay) {
  const auto dir = scratch_dir();
  const auto bed = make_bed(dir);
  for (const char* center : {"1", "2"}) {
    const auto out = dir / (std::string("p") + center + ".h5");
    const auto r = run_cli({"profile", bed.string(), "--particle-diameter-px", "4", "--base-y", "80",
                            "--strip-center-d", center, "--strip-height-d", "2", "--binarize", "-o", out.string(),
                            "--no-pictures", "-q"});
    ASSERT_EQ(r.exit_code, 0) << r.output;
    sv::H5Reader h(out.string());
    const auto xd = h.read<float>("/profile/x_d");
    EXPECT_FLOAT_EQ(xd[1], 1.5f / 4.0f);
    // centre c diameters above row 80, 8 px high: rows 80 - 4c -4 .. 80 - 4c + 4
    EXPECT_EQ(h.attr_int("/profile", "strip_row_begin"), 80 - 4 * std::stoi(center) - 4);
    const auto mean = h.read<float>("/profile/mean");
    for (float v : mean) {
      EXPECT_GE(v, 0.0f);  // binary input: a solid fraction
      EXPECT_LE(v, 1.0f);
    }
  }
  const auto fig = dir / "overlay.png";
  const auto r = run_cli({"profile", "--overlay", (dir / "p1.h5").string(), (dir / "p2.h5").string(), "--labels",
                          "1 d", "2 d", "-o", fig.string()});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const cv::Mat img = cv::imread(fig.string());
  EXPECT_GT(img.cols, 500);
  const auto bad = run_cli({"profile", "--overlay", (dir / "p1.h5").string(), "--labels", "a", "b", "-o",
                            (dir / "o2.png").string()});
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_TRUE(contains(bad.output, "--labels")) << bad.output;
}

TEST(Cli, BinarizeToHdf5VideoAndPngs) {
  const auto dir = scratch_dir();
  const auto bed = make_bed(dir, "bed.mkv", 12);
  ASSERT_EQ(run_cli({"binarize", bed.string(), "-o", (dir / "b.h5").string(), "--background", "5", "-q"}).exit_code, 0);
  sv::H5Reader h((dir / "b.h5").string());
  std::vector<hsize_t> dims;
  const auto px = h.read<std::uint8_t>("/frames", &dims);
  EXPECT_EQ(dims, (std::vector<hsize_t>{12, 96, 128}));
  std::size_t on = 0;
  for (auto v : px) {
    ASSERT_TRUE(v == 0 || v == 255);
    on += v == 255;
  }
  EXPECT_GT(on, 0u);
  EXPECT_LT(on, px.size() / 2);  // particles are a minority of the frame
  ASSERT_EQ(run_cli({"binarize", bed.string(), "-o", (dir / "b.mkv").string(), "-q"}).exit_code, 0);
  EXPECT_EQ(sv::probe_movie((dir / "b.mkv").string()).frame_count, 12);
  fs::create_directory(dir / "png");
  ASSERT_EQ(run_cli({"binarize", bed.string(), "--frames", "0:12:3", "-o", (dir / "png/b_%03d.png").string(), "-q"})
                .exit_code,
            0);
  EXPECT_EQ(list_dir(dir / "png"), (std::vector<std::string>{"b_000.png", "b_001.png", "b_002.png", "b_003.png"}));
}

TEST(CliErrors, BadInputLeavesNoOutput) {
  const auto dir = scratch_dir();
  const auto bed = make_bed(dir);
  const std::vector<std::string> only_bed{"bed.mkv"};
  const auto out = (dir / "o.h5").string();
  expect_clean_failure(run_cli({"profile", (dir / "missing.avi").string(), "--strip-y", "1:2", "-o", out}),
                       "missing.avi", dir, only_bed);
  expect_clean_failure(run_cli({"profile", bed.string(), "--strip-y", "90:120", "-o", out}), "--strip-y", dir, only_bed);
  expect_clean_failure(run_cli({"profile", bed.string(), "--strip-y", "9-12", "-o", out}), "--strip-y", dir, only_bed);
  expect_clean_failure(run_cli({"profile", bed.string(), "--strip-y", "1:5", "--roi", "100,0,50,50", "-o", out}),
                       "--roi", dir, only_bed);
  expect_clean_failure(run_cli({"profile", bed.string(), "--strip-y", "1:5", "--frames", "x:3", "-o", out}), "--frames",
                       dir, only_bed);
  expect_clean_failure(run_cli({"binarize", bed.string(), "--threshold", "fixed", "--level", "2", "-o", out}), "--level",
                       dir, only_bed);
  expect_clean_failure(run_cli({"binarize", bed.string(), "-o", (dir / "o.xyz").string()}), "o.xyz", dir, only_bed);
  expect_clean_failure(run_cli({"profile", bed.string(), "--strip-y", "1:5", "-o", (dir / "nodir/o.h5").string()}),
                       "nodir", dir, only_bed);
}

TEST(CliErrors, ZeroFramesMismatchedSequenceAndTruncation) {
  const auto dir = scratch_dir();
  {
    sv::H5Writer w((dir / "zero.h5").string());
    std::vector<std::uint8_t> none;
    w.write("/frames", none.data(), {0, 8, 8});
  }
  expect_clean_failure(run_cli({"binarize", (dir / "zero.h5").string(), "-o", (dir / "o.h5").string()}), "no frames",
                       dir, {"zero.h5"});
  fs::create_directory(dir / "seq");
  cv::imwrite((dir / "seq/f1.png").string(), cv::Mat(16, 16, CV_8U, cv::Scalar(10)));
  cv::imwrite((dir / "seq/f2.png").string(), cv::Mat(16, 20, CV_8U, cv::Scalar(10)));
  expect_clean_failure(run_cli({"profile", (dir / "seq").string(), "--strip-y", "2:4", "-o", (dir / "o.h5").string()}),
                       "f2.png", dir, {"seq", "zero.h5"});
  // A video cut in half: an error by default, the readable frames with --allow-truncated.
  const auto bed = make_bed(dir, "cut.mkv", 60);
  fs::resize_file(bed, fs::file_size(bed) / 2);
  expect_clean_failure(run_cli({"profile", bed.string(), "--strip-y", "2:4", "-o", (dir / "o.h5").string()}),
                       "truncated", dir, {"cut.mkv", "seq", "zero.h5"});
  const auto r = run_cli({"profile", bed.string(), "--strip-y", "2:4", "--allow-truncated", "--no-pictures", "-o",
                          (dir / "o.h5").string(), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "lost")) << r.output;
  sv::H5Reader h((dir / "o.h5").string());
  const auto n = h.attr_int("/profile", "frames");
  EXPECT_GT(n, 5);
  EXPECT_LT(n, 60);
  EXPECT_EQ(h.attr_int("/profile", "frames_lost"), 60 - n);
}

TEST(Cli, CtrlCKeepsAPartialFileThatSaysSo) {
  // A long input (30000 small frames in an HDF5 stack) so that the run is still
  // going when the signal arrives; SIGINT once, as a user's Ctrl-C.
  const auto dir = scratch_dir();
  const int frames = 30000;
  {
    sv::H5Writer w((dir / "long.h5").string());
    std::vector<std::uint8_t> px(static_cast<std::size_t>(frames) * 16 * 16);
    for (std::size_t i = 0; i < px.size(); ++i) px[i] = static_cast<std::uint8_t>(i * 7);
    w.write("/frames", px.data(), {static_cast<hsize_t>(frames), 16, 16});
  }
  const auto out = dir / "p.h5";
  const auto partial = dir / "p.partial.h5";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string in = (dir / "long.h5").string(), o = out.string();
    execl(SHAKELAB_CLI, SHAKELAB_CLI, "profile", in.c_str(), "--strip-y", "4:8", "-o", o.c_str(), "-q",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  // Wait until the run has started writing, then interrupt it.
  for (int i = 0; i < 2000 && !fs::exists(partial); ++i) usleep(5000);
  usleep(100000);
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  EXPECT_FALSE(fs::exists(out));  // nothing that looks complete
  ASSERT_TRUE(fs::exists(partial));
  sv::H5Reader h(partial.string());
  EXPECT_EQ(h.attr_int("/profile", "complete"), 0);
  const auto n = h.attr_int("/profile", "frames");
  EXPECT_GT(n, 0);
  EXPECT_LT(n, frames);
  EXPECT_EQ(h.dims("/profile/intensity")[0], static_cast<hsize_t>(n));  // what was done is kept
}
