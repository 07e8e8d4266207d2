// .partial outputs: written under a temporary name, renamed by commit(), removed
// when not committed, kept when asked to after an interruption.
#include "shakelab/core/output_file.hpp"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace shakelab::core
