#include "shakelab/core/hdf5_api.hpp"

#include <dlfcn.h>

#include <atomic>
#include <cstdlib>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "shakelab/core/error.hpp"

#ifndef SHAKELAB_HDF5_SONAME
#error "SHAKELAB_HDF5_SONAME (the soname of the libhdf5 found at configure time) must be defined"
#endif
#ifndef SHAKELAB_HDF5_LIBRARY
#define SHAKELAB_HDF5_LIBRARY ""
#endif

namespace shakelab::core {
namespace {

std::atomic<bool> g_loaded{false};

Hdf5Api load() {
  std::vector<std::string> candidates;
  if (const char* e = std::getenv("SHAKELAB_HDF5_LIBRARY"); e != nullptr && *e != '\0') {
    candidates.emplace_back(e);
  } else {
    candidates.emplace_back(SHAKELAB_HDF5_SONAME);
    if (*SHAKELAB_HDF5_LIBRARY != '\0' && std::string(SHAKELAB_HDF5_LIBRARY) != SHAKELAB_HDF5_SONAME)
      candidates.emplace_back(SHAKELAB_HDF5_LIBRARY);
  }
  void* h = nullptr;
  std::string tried;
  Hdf5Api api;
  for (const auto& c : candidates) {
    // Lazy binding inside libhdf5 and its dependencies, as when it was linked (the
    // table's own addresses are resolved below, all at once); local: its symbols
    // are reached only through the table.
    h = dlopen(c.c_str(), RTLD_LAZY | RTLD_LOCAL);
    if (h != nullptr) {
      api.library = c;
      break;
    }
    const char* why = dlerror();
    tried += "\n  " + c + ": " + (why != nullptr ? why : "dlopen failed");
  }
  const std::string needed = " (needed to read or write HDF5 files; shakelab was built against " SHAKELAB_HDF5_SONAME
                             ", Debian package libhdf5-103-1; the environment variable SHAKELAB_HDF5_LIBRARY "
                             "names another file)";
  if (h == nullptr) throw Error("cannot load the HDF5 library" + needed + ":" + tried);
  std::string missing;
#define SHAKELAB_HDF5_RESOLVE(name)                                              \
  api.name = reinterpret_cast<decltype(api.name)>(dlsym(h, #name));             \
  if (api.name == nullptr) missing += std::string(missing.empty() ? "" : ", ") + #name;
  SHAKELAB_HDF5_FUNCTIONS(SHAKELAB_HDF5_RESOLVE)
#undef SHAKELAB_HDF5_RESOLVE
  // The predefined identifiers are variables. A program that links libhdf5 itself (the
  // tests) may hold its own copies of those it uses (copy relocations of a PIE), and
  // libhdf5's code then sets and reads the program's copies, not its own: where the
  // library is the one in the global scope, the variable is looked up there first,
  // as the loader bound libhdf5's own references.
  const bool global = dlsym(RTLD_DEFAULT, "H5open") == reinterpret_cast<void*>(api.H5open);
  const auto variable = [&](const char* name) {
    void* p = global ? dlsym(RTLD_DEFAULT, name) : nullptr;
    return static_cast<const hid_t*>(p != nullptr ? p : dlsym(h, name));
  };
  std::vector<const hid_t*> ids;
#define SHAKELAB_HDF5_RESOLVE_ID(name)                                           \
  ids.push_back(variable(#name));                                                \
  if (ids.back() == nullptr) missing += std::string(missing.empty() ? "" : ", ") + #name;
  SHAKELAB_HDF5_IDS(SHAKELAB_HDF5_RESOLVE_ID)
#undef SHAKELAB_HDF5_RESOLVE_ID
  // The handle is kept (never dlclose'd): libhdf5 registers an atexit handler and
  // its identifiers live as long as the process.
  if (!missing.empty()) throw Error("the HDF5 library " + api.library + needed + " lacks " + missing);
  unsigned major = 0, minor = 0, release = 0;
  if (api.H5get_libversion(&major, &minor, &release) < 0 || major != H5_VERS_MAJOR || minor != H5_VERS_MINOR)
    throw Error("the HDF5 library " + api.library + " is version " + std::to_string(major) + "." +
                std::to_string(minor) + "." + std::to_string(release) + ", but shakelab was built with the headers of " +
                std::to_string(H5_VERS_MAJOR) + "." + std::to_string(H5_VERS_MINOR) + "." +
                std::to_string(H5_VERS_RELEASE) + needed);
  if (api.H5open() < 0) throw Error("the HDF5 library " + api.library + " failed to initialise (H5open)");
  // The predefined identifiers are set by H5open.
  std::size_t k = 0;
#define SHAKELAB_HDF5_COPY_ID(name) api.name = *ids[k++];
  SHAKELAB_HDF5_IDS(SHAKELAB_HDF5_COPY_ID)
#undef SHAKELAB_HDF5_COPY_ID
  g_loaded.store(true, std::memory_order_release);
  return api;
}

}  // namespace

const Hdf5Api& hdf5_api() {
  // A throwing initialiser leaves the static uninitialised: the next call tries again.
  static const Hdf5Api api = load();
  return api;
}

bool hdf5_loaded() { return g_loaded.load(std::memory_order_acquire); }

bool hdf5_preload() noexcept {
  try {
    hdf5_api();
    return true;
  } catch (...) {
    return false;  // reported by the first real use, which tries again
  }
}

namespace {
// The background loader of hdf5_preload_in_background. A function-local static, so
// it exists before its first use and its destructor (which joins) runs at exit.
struct BackgroundLoad {
  std::mutex mutex;
  std::thread thread;
  void join() noexcept {
    std::lock_guard lock(mutex);
    if (thread.joinable() && thread.get_id() != std::this_thread::get_id()) thread.join();
  }
  ~BackgroundLoad() { join(); }
};
BackgroundLoad& background_load() {
  static BackgroundLoad b;
  return b;
}
}  // namespace

void hdf5_preload_in_background(std::function<void()> first) {
  BackgroundLoad& b = background_load();
  b.join();  // an earlier command in the same process (the tests) whose run threw
  std::lock_guard lock(b.mutex);
  b.thread = std::thread([first = std::move(first)] {
    try {
      if (first) first();
    } catch (...) {
      // (out of memory) the command's own use reports what goes wrong
    }
    hdf5_preload();
  });
}

void hdf5_preload_join() noexcept { background_load().join(); }

herr_t hdf5_close(hid_t id) noexcept {
  if (id < 0 || !hdf5_loaded()) return -1;  // no library: no identifier to close
  const Hdf5Api& h = hdf5_api();
  switch (h.H5Iget_type(id)) {
    case H5I_FILE:
      return h.H5Fclose(id);
    case H5I_GROUP:
      return h.H5Gclose(id);
    case H5I_DATATYPE:
      return h.H5Tclose(id);
    case H5I_DATASPACE:
      return h.H5Sclose(id);
    case H5I_DATASET:
      return h.H5Dclose(id);
    case H5I_ATTR:
      return h.H5Aclose(id);
    case H5I_GENPROP_LST:
      return h.H5Pclose(id);
    case H5I_ERROR_STACK:
      return h.H5Eclose_stack(id);
    default:
      return h.H5Idec_ref(id) < 0 ? -1 : 0;
  }
}

}  // namespace shakelab::core
