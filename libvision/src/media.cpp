#include "shakelab/vision/media.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <mutex>

#include "shakelab/vision/error.hpp"

namespace fs = std::filesystem;

namespace shakelab::vision::media {
namespace {

constexpr const char* kModuleName = "libshakelab_media.so";
std::once_flag g_once;
const Api* g_api = nullptr;
std::string g_error;
std::atomic<bool> g_loaded{false};

fs::path executable_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : exe.parent_path();
}

void load() {
  std::vector<std::string> tried;
  if (const char* env = std::getenv("SHAKELAB_MEDIA_MODULE"); env && *env) tried.emplace_back(env);
  const fs::path dir = executable_dir();
  if (!dir.empty()) {
    tried.push_back((dir / kModuleName).string());
    tried.push_back((dir / ".." / "lib" / "shakelab" / kModuleName).string());
  }
#ifdef SHAKELAB_MEDIA_MODULE_BUILD_PATH
  tried.emplace_back(SHAKELAB_MEDIA_MODULE_BUILD_PATH);
#endif
  std::string why;
  for (const auto& path : tried) {
    std::error_code ec;
    if (!fs::exists(path, ec)) {
      why += "\n  " + path + ": not found";
      continue;
    }
    void* h = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!h) {
      const char* e = dlerror();
      why += "\n  " + path + ": " + (e ? e : "dlopen failed");
      continue;
    }
    using Entry = const Api* (*)();
    auto entry = reinterpret_cast<Entry>(dlsym(h, "shakelab_media_api_v1"));
    const Api* a = entry ? entry() : nullptr;
    if (!a || a->version != kApiVersion) {
      why += "\n  " + path + ": not a shakelab media module of API version " + std::to_string(kApiVersion);
      dlclose(h);
      continue;
    }
    g_api = a;  // the handle stays open for the life of the process
    g_loaded = true;
    return;
  }
  g_error = std::string("cannot load the image/video codec module ") + kModuleName +
            " (needed to read or write image and video files; set SHAKELAB_MEDIA_MODULE to its path). Tried:" + why;
}

}  // namespace

const Api& api() {
  std::call_once(g_once, load);
  if (!g_api) throw Error(g_error);
  return *g_api;
}

bool loaded() { return g_loaded; }

cv::Mat imread(const std::string& path, int flags) { return api().imread(path, flags); }

bool imwrite(const std::string& path, const cv::Mat& image, const std::vector<int>& params) {
  return api().imwrite(path, image, params);
}

bool VideoCapture::open(const std::string& path, int api_preference) {
  if (!impl_) impl_.reset(api().new_capture());
  return impl_->open(path, api_preference);
}

bool VideoWriter::open(const std::string& path, int api_preference, int fourcc, double fps, cv::Size size, bool color) {
  if (!impl_) impl_.reset(api().new_writer());
  return impl_->open(path, api_preference, fourcc, fps, size, color);
}

}  // namespace shakelab::vision::media
