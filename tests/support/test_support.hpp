#pragma once
// Helpers shared by the test suites.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace shakelab::test {

// A fresh, empty scratch directory for one test, under the build tree:
// test_tmp/<suite>.<test>/ (removed and recreated on each run).
std::filesystem::path scratch_dir();

// Seed for random tests: SHAKELAB_SEED from the environment if set, else `fallback`.
// The value used is printed, so a failure can be reproduced.
std::uint64_t test_seed(std::uint64_t fallback);

// Scale factor for test sizes (SHAKELAB_TEST_SCALE, default 1; the sanitizer
// preset sets 0.25 so that slow instrumented builds stay within CI time).
double test_scale();

// Run the shakelab binary with arguments (shell-quoted here); captures stdout and
// stderr together. Returns the exit code.
struct CommandResult {
  int exit_code = -1;
  std::string output;
};
CommandResult run_cli(const std::vector<std::string>& args);

// Reference data from ../shared/data (empty path if it is absent; tests then
// GTEST_SKIP with a message).
std::filesystem::path shared_data(const std::string& relative);

// Files in a directory (names only), for checking that no output was left behind.
std::vector<std::string> list_dir(const std::filesystem::path& dir);

}  // namespace shakelab::test

namespace shakelab::test {

// Every dataset of an HDF5 file, as full paths ("/piv/u"), sorted.
std::vector<std::string> hdf5_datasets(const std::string& path);

// The datasets of `h5_path` that docs/formats.md does not describe. A dataset
// /a/b/leaf counts as described when the document has `/a/b/leaf` in backticks, or a
// line that names `/a/b/...` and also `leaf` in backticks (the tables' shorthand
// "`/symmetry/column_begin_px`, `column_end_px`"), or `/a/b/<column>` with `leaf`
// in backticks anywhere (the simulation's series columns).
std::vector<std::string> undocumented_datasets(const std::string& h5_path);

}  // namespace shakelab::test
