#include "shakelab/vision/media.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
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
constexpr const char* kTiffIoName = "libshakelab_tiffio.so";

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
#ifdef SHAKELAB_TIFFIO_MODULE_BUILD_PATH
constexpr const char* kTiffIoBuildPath = SHAKELAB_TIFFIO_MODULE_BUILD_PATH;
#else
constexpr const char* kTiffIoBuildPath = nullptr;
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

// The light PNG and TIFF modules: optional. When one is missing (or both are
// disabled with SHAKELAB_NO_IMAGEIO=1), its files go to the codec module, with the
// same result.
bool light_modules_off() {
  const char* off = std::getenv("SHAKELAB_NO_IMAGEIO");
  return off && *off && std::string(off) != "0";
}

std::once_flag g_png_once, g_tiff_once;
const detail::ImageIoApi* g_png = nullptr;
const detail::ImageIoApi* g_tiff = nullptr;

const detail::ImageIoApi* png_module() {
  std::call_once(g_png_once, [] {
    if (light_modules_off()) return;
    std::string why;
    g_png = open_module<detail::ImageIoApi>(kImageIoName, "SHAKELAB_IMAGEIO_MODULE", kImageIoBuildPath,
                                            "shakelab_imageio_api_v1", detail::kImageIoApiVersion, why);
  });
  return g_png;
}

const detail::ImageIoApi* tiff_module() {
  std::call_once(g_tiff_once, [] {
    if (light_modules_off()) return;
    std::string why;
    g_tiff = open_module<detail::ImageIoApi>(kTiffIoName, "SHAKELAB_TIFFIO_MODULE", kTiffIoBuildPath,
                                             "shakelab_tiffio_api_v1", detail::kImageIoApiVersion, why);
  });
  return g_tiff;
}

// The kind of image file by its first bytes (kOther when it cannot be read: the
// codec module then reports it as OpenCV does).
detail::ImageKind file_kind(const std::string& path) {
  unsigned char sig[8] = {};
  std::size_t got = 0;
  if (std::FILE* f = std::fopen(path.c_str(), "rb")) {
    got = std::fread(sig, 1, sizeof sig, f);
    std::fclose(f);
  }
  return detail::image_kind(sig, got);
}

}  // namespace

const Api& api() {
  std::call_once(g_once, load);
  if (!g_api) throw Error(g_error);
  return *g_api;
}

bool loaded() { return g_loaded; }

bool imageio_available() { return png_module() != nullptr; }

bool tiffio_available() { return tiff_module() != nullptr; }

void preload_reader_for(const std::string& path) {
  switch (file_kind(path)) {
    case detail::ImageKind::kPng:
      png_module();
      break;
    case detail::ImageKind::kTiff:
      tiff_module();
      break;
    case detail::ImageKind::kOther:
      break;
  }
}

cv::Mat imread(const std::string& path, int flags) {
  const detail::ImageKind kind = file_kind(path);
  const detail::ImageIoApi* io = kind == detail::ImageKind::kPng    ? png_module()
                                 : kind == detail::ImageKind::kTiff ? tiff_module()
                                                                    : nullptr;
  if (io) {
    cv::Mat out;
    if (io->imread(path, flags, out) == detail::kDone) return out;
  }
  return api().imread(path, flags);
}

static_assert(kImwritePngFilterNone == detail::kPngFilterNoneParam, "one parameter id, two headers");

bool imwrite(const std::string& path, const cv::Mat& image, const std::vector<int>& params) {
  if (const auto* io = png_module())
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
