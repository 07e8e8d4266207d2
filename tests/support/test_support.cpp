#include "test_support.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <sys/wait.h>

namespace fs = std::filesystem;

namespace shakelab::test {

fs::path scratch_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "no_test";
  for (auto& c : name)
    if (c == '/') c = '_';
  const fs::path dir = fs::path(SHAKELAB_TEST_TMP_DIR) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::uint64_t test_seed(std::uint64_t fallback) {
  std::uint64_t seed = fallback;
  if (const char* s = std::getenv("SHAKELAB_SEED")) seed = std::strtoull(s, nullptr, 10);
  std::cout << "[ seed     ] " << seed << " (override with SHAKELAB_SEED)\n";
  return seed;
}

double test_scale() {
  if (const char* s = std::getenv("SHAKELAB_TEST_SCALE")) {
    const double v = std::atof(s);
    if (v > 0) return v;
  }
  return 1.0;
}

CommandResult run_cli(const std::vector<std::string>& args) {
  std::string cmd = "'" + std::string(SHAKELAB_CLI) + "'";
  for (const auto& a : args) {
    std::string q = "'";
    for (char c : a) q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
    cmd += " " + q + "'";
  }
  cmd += " 2>&1";
  CommandResult r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), static_cast<int>(buf.size()), p)) r.output += buf.data();
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

fs::path shared_data(const std::string& relative) {
  const fs::path p = fs::path(SHAKELAB_SHARED_DATA_DIR) / relative;
  return fs::exists(p) ? p : fs::path();
}

std::vector<std::string> list_dir(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace shakelab::test

// ------------------------------------------------------------ formats.md check
#include <H5Cpp.h>

#include <algorithm>
#include <fstream>
#include <sstream>

namespace shakelab::test {
namespace {
herr_t collect(hid_t, const char* name, const H5O_info_t* info, void* data) {
  if (info->type == H5O_TYPE_DATASET) static_cast<std::vector<std::string>*>(data)->push_back("/" + std::string(name));
  return 0;
}
}  // namespace

std::vector<std::string> hdf5_datasets(const std::string& path) {
  std::vector<std::string> out;
  H5::H5File f(path, H5F_ACC_RDONLY);
  H5Ovisit2(f.getId(), H5_INDEX_NAME, H5_ITER_INC, collect, &out, H5O_INFO_BASIC);
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::string> undocumented_datasets(const std::string& h5_path) {
  std::ifstream in(std::string(SHAKELAB_SOURCE_DIR) + "/docs/formats.md");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string doc = ss.str();
  std::vector<std::string> lines;
  {
    std::istringstream ls(doc);
    for (std::string line; std::getline(ls, line);) lines.push_back(line);
  }
  std::vector<std::string> missing;
  for (const auto& d : hdf5_datasets(h5_path)) {
    if (doc.find("`" + d + "`") != std::string::npos) continue;
    const auto slash = d.rfind('/');
    const std::string parent = d.substr(0, slash), leaf = "`" + d.substr(slash + 1) + "`";
    bool ok = doc.find("`" + parent + "/<column>`") != std::string::npos && doc.find(leaf) != std::string::npos;
    for (const auto& line : lines)
      if (!ok && line.find("`" + parent + "/") != std::string::npos && line.find(leaf) != std::string::npos) ok = true;
    if (!ok) missing.push_back(d);
  }
  return missing;
}

}  // namespace shakelab::test
