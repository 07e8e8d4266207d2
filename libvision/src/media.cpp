#include "shakelab/vision/media.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <mutex>

#include "../media/imageio_api.hpp"
#include "shakelab/vision/error.hpp"

namespace fs = std::filesystem;

namespace shakelab::vision::media {
namespace {

constexpr const char* kModuleName = "libshakelab_media.so";
constexpr const char* kImageIoName = "libshakelab_imageio.so";

fs::path executable_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : exe.parent_path();
}

// dlopens the first of: $`env_var`, beside the executable, ../lib/shakelab/, the
// build-tree path; returns the entry point's result (nullptr with `why` filled in
// when none loads).
template <class Api>
const Api* open_module(const char* name, const char* env_var, const char* build_path, const char* entry_name,
                       int version, std::string& why) {
  std::vector<std::string> tried;
  if (const char* env = std::getenv(env_var); env && *env) tried.emplace_back(env);
  const fs::path dir = executable_dir();
  if (!dir.empty()) {
    tried.push_back((dir / name).string());
    tried.push_back((dir / ".." / "lib" / "shakelab" / name).string());
  }
  if (build_path && *build_path) tried.emplace_back(build_path);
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
    auto entry = reinterpret_cast<Entry>(dlsym(h, entry_name));
    const Api* a = entry ? entry() : nullptr;
    if (!a || a->version != version) {
      why += "\n  " + path + ": not a shakelab module of API version " + std::to_string(version);
      dlclose(h);
      continue;
    }
    return a;  // the handle stays open for the life of the process
  }
  return nullptr;
}

#ifdef SHAKELAB_MEDIA_MODULE_BUILD_PATH
constexpr const char* kModuleBuildPath = SHAKELAB_MEDIA_MODULE_BUILD_PATH;
#else
constexpr const char* kModuleBuildPath = nullptr;
#endif
#ifdef SHAKELAB_IMAGEIO_MODULE_BUILD_PATH
constexpr const char* kImageIoBuildPath = SHAKELAB_IMAGEIO_MODULE_BUILD_PATH;
#else
constexpr const char* kImageIoBuildPath = nullptr;
#endif

std::once_flag g_once;
const Api* g_api = nullptr;
std::string g_error;
std::atomic<bool> g_loaded{false};

void load() {
  std::string why;
  g_api = open_module<Api>(kModuleName, "SHAKELAB_MEDIA_MODULE", kModuleBuildPath, "shakelab_media_api_v1",
                           kApiVersion, why);
  if (g_api) {
    g_loaded = true;
    return;
  }
  g_error = std::string("cannot load the image/video codec module ") + kModuleName +
            " (needed to read or write image and video files; set SHAKELAB_MEDIA_MODULE to its path). Tried:" + why;
}

// The light PNG/TIFF module: optional. When it is missing (or disabled with
// SHAKELAB_NO_IMAGEIO=1), every file goes to the codec module, with the same result.
std::once_flag g_io_once;
const detail::ImageIoApi* g_io = nullptr;

const detail::ImageIoApi* imageio() {
  std::call_once(g_io_once, [] {
    if (const char* off = std::getenv("SHAKELAB_NO_IMAGEIO"); off && *off && std::string(off) != "0") return;
    std::string why;
    g_io = open_module<detail::ImageIoApi>(kImageIoName, "SHAKELAB_IMAGEIO_MODULE", kImageIoBuildPath,
                                           "shakelab_imageio_api_v1", detail::kImageIoApiVersion, why);
  });
  return g_io;
}

}  // namespace

const Api& api() {
  std::call_once(g_once, load);
  if (!g_api) throw Error(g_error);
  return *g_api;
}

bool loaded() { return g_loaded; }

bool imageio_available() { return imageio() != nullptr; }

cv::Mat imread(const std::string& path, int flags) {
  if (const auto* io = imageio()) {
    cv::Mat out;
    if (io->imread(path, flags, out) == detail::kDone) return out;
  }
  return api().imread(path, flags);
}

bool imwrite(const std::string& path, const cv::Mat& image, const std::vector<int>& params) {
  if (const auto* io = imageio())
    if (io->imwrite_png(path, image, params) == detail::kDone) return true;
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
