// The one CLI::App of shakelab (see app.hpp).
#include "app.hpp"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <malloc.h>
#include <sys/mman.h>
#include <opencv2/core/utils/logger.hpp>

#include "common.hpp"
#include "guard.hpp"
#include "shakelab/core/hdf5_handle.hpp"
#include "shakelab/core/output_file.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/media.hpp"

namespace shakelab::tools {
namespace {

void add_common_flags(CLI::App& app, AppFlags& flags) {
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
    if (sub->get_option_no_throw("--overwrite-partial") == nullptr)
      sub->add_flag("--overwrite-partial", flags.overwrite_partial,
                    "Remove a .partial output kept by an earlier (interrupted) run instead of moving it aside");
    if (sub->get_option_no_throw("--verbose") == nullptr)
      sub->add_flag("--verbose", flags.verbose, "Show the log lines of OpenCV and FFmpeg");
  }
}

// Start-up prefetch (issue 14). libhdf5 and the ~40 libraries it pulls in take
// 10-20 ms to load, and a command that writes or reads an .h5 file loads them on its
// first HDF5 call (hdf5_api.hpp), after it has read its images and set up its work.
// As soon as the command line is parsed we know which files it will touch, so a
// background thread loads them then, while the command reads its inputs, plans its
// FFTs and runs its analysis. The dynamic loader serialises dlopen calls (one lock),
// so the thread first loads the image modules the inputs need (their first use
// would wait behind libhdf5 otherwise; media::imread then finds them loaded), then
// libhdf5. Results are unchanged: every use still goes through the same
// std::call_once / static initialisation and waits for the load in progress; a
// failure is swallowed here and reported by the first real use.
class Prefetch {
 public:
  void start(std::vector<std::string> images, bool hdf5) {
    // Image modules alone are not worth a thread: the command's first imread,
    // right after this, loads them.
    if (!hdf5) return;
    // SHAKELAB_NO_PREFETCH=1: no thread (measurements of what it saves; a fallback).
    if (const char* off = std::getenv("SHAKELAB_NO_PREFETCH"); off && *off && std::string(off) != "0") return;
    // The thread is libvision core's, so that the HDF5 probe can join it before it
    // forks (core/hdf5_probe.hpp).
    core::hdf5_preload_in_background([images = std::move(images)] {
      for (const auto& p : images) shakelab::vision::media::preload_reader_for(p);
    });
  }
  void wait() { core::hdf5_preload_join(); }
};
Prefetch g_prefetch;

// The main thread's heap in transparent huge pages where the kernel offers them
// (issue 14, start-up). On the development machine (a virtual machine) every first
// touch of a 4 KiB page costs 10-15 us of CPU (~17 us measured for fresh anonymous
// memory, 8 MiB: 36 CPU ms in 4 KiB pages, under 1 ms in 2 MiB pages), and a one-pair
// `piv` touches ~5 MiB of heap (the picture, the heat map's canvas, HDF5's metadata
// cache, zlib's state): over 1 000 of its ~2 500 faults. The heap is grown once by
// `kReserve` and its 2 MiB-aligned interior marked MADV_HUGEPAGE ("madvise" is
// Debian's default THP mode; with "never" the call is refused and nothing changes),
// then freed: M_TRIM_THRESHOLD (build_app) keeps it as the heap's top, from which
// the following allocations are carved, so the heap's first ~60 MiB then fault in
// 2 MiB at a time. Only what is touched is backed, rounded up to 2 MiB. Blocks
// must stay below M_MMAP_THRESHOLD to come from the heap at all. Allocation
// results and contents are unchanged. SHAKELAB_NO_HUGEPAGES=1 leaves the heap as
// it was (measurements of what it saves; a fallback).
void heap_in_huge_pages() {
  static const bool done = [] {
#if defined(__SANITIZE_ADDRESS__)
    return true;  // the sanitizer's allocator is not glibc's heap
#endif
    if (const char* off = std::getenv("SHAKELAB_NO_HUGEPAGES"); off && *off && std::string(off) != "0") return true;
    // Two blocks, each below M_MMAP_THRESHOLD (so both come from the heap's top, one
    // after the other): 60 MiB in all, what a 1024^2 movie on 2 threads keeps on
    // this heap (PairStream's frames, the pipeline workers' scratch images: ~56 MB);
    // a one-pair run touches ~5 MiB of it. Only what is touched is backed.
    constexpr std::size_t kHuge = std::size_t{2} << 20, kBlock = std::size_t{30} << 20;
    void* block = std::malloc(kBlock);
    if (block == nullptr) return true;
    void* second = std::malloc(kBlock);
    const auto at = reinterpret_cast<std::uintptr_t>(block);
    const auto at2 = reinterpret_cast<std::uintptr_t>(second);
    // Contiguous (the second carved from the top right after the first): one range.
    const bool joined = second != nullptr && at2 > at && at2 - at < kBlock + kHuge;
    const auto lo = (at + kHuge - 1) & ~(kHuge - 1);
    const auto hi = ((joined ? at2 : at) + kBlock) & ~(kHuge - 1);
    if (hi <= lo || madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE) != 0) {
      std::free(second);
      std::free(block);  // no THP here: 4 KiB pages as before
      return true;
    }
    std::free(second);
    std::free(block);  // back to the heap's top, which starts at `block` again
    // The heap below `lo` (0-2 MiB, where ASLR put the heap's start) would still
    // fault 4 KiB at a time, and most of a short run's allocations land there: it is
    // taken by one block that is never freed nor touched (its pages stay unbacked;
    // its header is in the page already in use), so the top starts at `lo`. glibc's
    // chunk of a request r spans r + 8 rounded up to 16 bytes from 16 bytes before
    // the pointer: a request of lo - at + 8 ends the chunk at `lo` exactly. Served
    // from a free bin instead of the top (not seen; nothing is freed this early), it
    // is given back and the head stays in 4 KiB pages.
    if (lo - at >= 64) {
      void* head = std::malloc(lo - at + 8);
      if (head != block) std::free(head);
    }
    return true;
  }();
  (void)done;
}

bool has_hdf5_extension(const std::string& path) {
  const auto dot = path.rfind('.');
  if (dot == std::string::npos) return false;
  std::string e = path.substr(dot + 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e == "h5" || e == "hdf5" || e == "he5";
}

// Whether `path` is an HDF5 file by its signature at offset 0 (HDF5 File Format
// Specification, superblock; files with a user block put it further on and are then
// found by their extension, or not prefetched).
bool has_hdf5_signature(const std::string& path) {
  static constexpr unsigned char kSig[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  unsigned char sig[8] = {};
  std::size_t got = 0;
  if (std::FILE* f = std::fopen(path.c_str(), "rb")) {
    got = std::fread(sig, 1, sizeof sig, f);
    std::fclose(f);
  }
  return got == sizeof sig && std::equal(sig, sig + 8, kSig);
}

void start_prefetch(const std::vector<PathUse>& uses) {
  std::vector<std::string> images;
  bool hdf5 = false;
  for (const auto& u : uses) {
    if (u.role == PathRole::kOutput) {
      hdf5 = hdf5 || has_hdf5_extension(u.path);
    } else if (u.role == PathRole::kInput) {
      if (has_hdf5_extension(u.path) || has_hdf5_signature(u.path))
        hdf5 = true;
      else
        images.push_back(u.path);  // preload_reader_for ignores files that are not PNG or TIFF
    }
  }
  g_prefetch.start(std::move(images), hdf5);
}

}  // namespace

void before_command(CLI::App& app, const AppFlags& flags) {
  if (!flags.verbose) {
    // OpenCV's FFmpeg backend reads this when it first initialises (-8 = AV_LOG_QUIET).
    setenv("OPENCV_FFMPEG_LOGLEVEL", "-8", 0);
    cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
    // Libraries may write to std::cerr after an error shakelab already reports (HDF5's
    // C++ API did, "DataSet::~DataSet - H5Dclose failed"; shakelab now calls the C API
    // through core/hdf5_api.hpp, whose error stack is silenced per thread); shakelab
    // itself writes to stderr only through stdio.
    std::cerr.rdbuf(nullptr);
  }
  core::set_overwrite_partial(flags.overwrite_partial);
  for (CLI::App* sub : app.get_subcommands()) {
    const auto uses = collect_paths(sub->get_name(), *sub);
    check_paths(sub->get_name(), uses);
    start_prefetch(uses);
  }
}

namespace {
// Every command with the function that registers it (one function may register two).
struct CommandEntry {
  const char* name;
  void (*add)(CLI::App&);
};
constexpr CommandEntry kCommands[] = {
    {"info", add_info_command},
    {"base", add_base_command},
    {"binarize", add_binarize_command},
    {"profile", add_profile_command},
    {"synth-bed", add_synth_bed_command},
    {"symmetry", add_symmetry_command},
    {"patterns", add_patterns_command},
    {"piv", add_piv_command},
    {"piv-synth", add_piv_synth_command},
    {"piv-eval", add_piv_eval_command},
    // libsim commands
    {"simulate", add_simulate_command},
    {"segregation", add_segregation_command},
    // renderer commands (issue 5)
    {"render", add_render_command},
    {"compare", add_compare_command},
    // parameter sweeps (issue 12)
    {"sweep", add_sweep_command},
    {"sweep-task", add_sweep_command},
    {"phase-diagram", add_phase_diagram_command},
};

bool has_command(CLI::App& app, const char* name) {
  return !app.get_subcommands([name](CLI::App* s) { return s->get_name() == name; }).empty();
}

// Registers the command named `command` only, when there is one and it registers
// that name; otherwise every command, in the order of kCommands (the order of
// `shakelab --help`).
void add_commands(CLI::App& app, const char* command) {
  if (command != nullptr)
    for (const auto& c : kCommands)
      if (std::string(c.name) == command) {
        c.add(app);
        if (has_command(app, command)) return;
        for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) app.remove_subcommand(sub);
        break;
      }
  void (*last)(CLI::App&) = nullptr;
  for (const auto& c : kCommands)
    if (c.add != last) c.add(app), last = c.add;
}
}  // namespace

void build_app(CLI::App& app, AppFlags& flags, const char* command) {
  // Freed memory stays in the heap for reuse instead of going back to the kernel and
  // being faulted in again: on the development machine (a virtual machine) a page
  // fault costs 10-15 us (first touch of fresh anonymous pages, measured), and a
  // one-pair `piv` takes ~2 500 of them (issue 14, start-up). glibc's defaults trim
  // the heap top above 128 KiB and map every block of 128 KiB or more on its own:
  // each HDF5 chunk compressed (zlib's ~256 KiB of state) then faulted its pages in
  // afresh. With these, blocks
  // up to 32 MiB (glibc's ceiling for this setting on 64-bit) come from the heap, and
  // up to 64 MiB of free heap top is kept: 120 fewer faults in a one-pair `piv`; a
  // process may hold up to 64 MiB of freed memory until it ends.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 64 << 20);
  heap_in_huge_pages();
  app.description(
      "shakelab: high-speed video analysis and event-driven simulation of vibrated granular matter.\n"
      "Run 'shakelab COMMAND --help' for the options of a command.\n"
      "Exit codes: 0 ok, 1 error in input/options/I-O, 2 usage, 3 internal error, 130 interrupted.");
  app.name("shakelab");
  app.set_version_flag("--version", std::string("shakelab ") + vision::shakelab_version());
  app.require_subcommand(1);
  app.fallthrough(false);
  add_commands(app, command);
  add_common_flags(app, flags);
  add_numeric_guards(app);
  app.parse_complete_callback([&app, &flags] { before_command(app, flags); });
  // The prefetch thread ends before the process does (it has long finished by then).
  app.final_callback([] { g_prefetch.wait(); });
}

}  // namespace shakelab::tools
