// .partial outputs: written under a temporary name, renamed by commit(), removed
// when not committed, kept when asked to after an interruption.
#include "shakelab/core/output_file.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <fstream>

#include "shakelab/core/error.hpp"
#include "test_support.hpp"

namespace shakelab::core {
namespace {

namespace fs = std::filesystem;

void touch(const fs::path& p) { std::ofstream(p) << "x"; }

TEST(OutputFile, CommitRenamesTheTemporaryFile) {
  const auto dir = test::scratch_dir();
  {
    OutputFile out(dir / "r.h5");
    EXPECT_EQ(out.temp_path(), dir / "r.partial.h5");
    touch(out.temp_path());
    EXPECT_FALSE(fs::exists(dir / "r.h5"));
    out.commit();
    EXPECT_TRUE(out.committed());
  }
  EXPECT_TRUE(fs::exists(dir / "r.h5"));
  EXPECT_EQ(test::list_dir(dir), std::vector<std::string>{"r.h5"});
}

TEST(OutputFile, UncommittedIsRemovedUnlessKept) {
  const auto dir = test::scratch_dir();
  {
    OutputFile out(dir / "failed.h5");
    touch(out.temp_path());
  }  // e.g. an exception: nothing that looks complete is left
  EXPECT_TRUE(test::list_dir(dir).empty());
  {
    OutputFile out(dir / "cut.h5");
    touch(out.temp_path());
    out.keep_partial();
  }
  EXPECT_EQ(test::list_dir(dir), std::vector<std::string>{"cut.partial.h5"});
}

TEST(OutputFile, RefusesAMissingDirectory) {
  const auto dir = test::scratch_dir();
  try {
    OutputFile out(dir / "no" / "x.h5");
    FAIL() << "accepted a missing directory";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no"), std::string::npos) << e.what();
  }
  EXPECT_EQ(partial_path("frames_%04d.png"), fs::path("frames_%04d.partial.png"));
}

// Issue 15: a second writer of the same output refuses instead of deleting the
// first one's partial (flock is per open file, so two OutputFiles in one process
// conflict exactly like two processes).
TEST(OutputFile, SecondWriterOfTheSameOutputRefuses) {
  const auto dir = test::scratch_dir();
  OutputFile first(dir / "same.h5");
  touch(first.temp_path());
  try {
    OutputFile second(dir / "same.h5");
    FAIL() << "a second writer was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("another shakelab run"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("same.h5"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::exists(first.temp_path())) << "the first run's partial was deleted";
  first.commit();
  OutputFile third(dir / "same.h5");  // the lock is released on commit
}

TEST(OutputFile, KeptPartialOfAnEarlierRunIsMovedAsideNotDeleted) {
  const auto dir = test::scratch_dir();
  std::vector<std::string> notices;
  set_notice_handler([&](const std::string& m) { notices.push_back(m); });
  {
    OutputFile out(dir / "run.h5");
    touch(out.temp_path());
    out.keep_partial();
  }
  {
    OutputFile again(dir / "run.h5");
    EXPECT_FALSE(fs::exists(again.temp_path()));
    EXPECT_TRUE(fs::exists(dir / "run.partial.1.h5"));
    touch(again.temp_path());
    again.commit();
  }
  ASSERT_EQ(notices.size(), 1u);
  EXPECT_NE(notices[0].find("run.partial.1.h5"), std::string::npos) << notices[0];
  EXPECT_EQ(test::list_dir(dir), (std::vector<std::string>{"run.h5", "run.partial.1.h5"}));
  {  // with --overwrite-partial the kept partial is removed (and said so)
    set_overwrite_partial(true);
    OutputFile out(dir / "x.h5");
    touch(out.temp_path());
    out.keep_partial();
  }
  {
    OutputFile out(dir / "x.h5");
    EXPECT_FALSE(fs::exists(out.temp_path()));
  }
  set_overwrite_partial(false);
  set_notice_handler(nullptr);
  EXPECT_EQ(notices.size(), 2u);
}

TEST(OutputFile, RefusesAReadOnlyDirectoryUpFront) {
  if (::geteuid() == 0) GTEST_SKIP() << "running as root: permission bits do not stop root, nothing to test";
  const auto dir = test::scratch_dir();
  fs::create_directory(dir / "ro");
  fs::permissions(dir / "ro", fs::perms::owner_read | fs::perms::owner_exec);
  EXPECT_THROW(OutputFile(dir / "ro" / "x.h5"), Error);
  fs::permissions(dir / "ro", fs::perms::owner_all);
}

}  // namespace
}  // namespace shakelab::core
