#include "shakelab/core/hdf5_probe.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "shakelab/core/error.hpp"
#include "shakelab/core/hdf5_api.hpp"
#include "shakelab/core/hdf5_io.hpp"

// Sanitizer runtime hook, present only in sanitized builds (weak: null otherwise).
extern "C" void __sanitizer_set_death_callback(void (*callback)(void)) __attribute__((weak));

namespace shakelab::core {
namespace {

// Exit status of a child that found the file asking for more than its memory bound.
constexpr int kExitMemory = 86;

// Under AddressSanitizer the address-space bound is not set: when one of ASan's own
// mmaps fails it reports a CHECK failure and then blocks on its lock (seen with GCC
// 12's libasan), so the child would only end at the time limit. There the bound
// applies to the values the walk reads itself (Walk::fits).
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kLimitAddressSpace = false;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kLimitAddressSpace = false;
#else
constexpr bool kLimitAddressSpace = true;
#endif
#else
constexpr bool kLimitAddressSpace = true;
#endif

// Set by the child's error handler when libhdf5 reports a failed allocation.
bool g_alloc_failed = false;

herr_t note_alloc_failure(unsigned, const H5E_error2_t* e, void*) {
  const Hdf5Api& h = hdf5_api();
  // Any major class: a failed malloc of a dense attribute's heap is (Heap, No space
  // available for allocation).
  if (e != nullptr && (e->min_num == h.H5E_NOSPACE_g || e->min_num == h.H5E_CANTALLOC_g))
    g_alloc_failed = true;
  return 0;
}
herr_t child_error_handler(hid_t stack, void*) {
  const Hdf5Api& h = hdf5_api();
  h.H5Ewalk2(stack, H5E_WALK_DOWNWARD, note_alloc_failure, nullptr);
  return 0;
}

struct Walk {
  hid_t file = -1;
  std::size_t memory_bytes = 0;
  char* where = nullptr;
  std::size_t where_size = 0;
  std::string object;  // path of the object being walked
  std::set<haddr_t> seen;
  bool over_budget = false;

  void note(const char* attr = nullptr) const {
    if (where == nullptr || where_size == 0) return;
    if (attr != nullptr)
      std::snprintf(where, where_size, "%s, attribute '%s'", object.c_str(), attr);
    else
      std::snprintf(where, where_size, "%s", object.c_str());
  }
  // The result of a libhdf5 call, after noting a failed allocation among the causes of
  // a failure (not every call reports through the automatic error handler: H5Aiterate2
  // in 1.10.8 does not).
  template <class R>
  R ok(R r) {
    const Hdf5Api& h = hdf5_api();
    if (r < 0) {
      h.H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, note_alloc_failure, nullptr);
      if (g_alloc_failed) over_budget = true;
    }
    return r;
  }
  // A buffer of `bytes` for a value the file declares; false (and the walk stops)
  // when that exceeds the bound: the reader would allocate it too.
  bool fits(double bytes) {
    if (bytes > static_cast<double>(memory_bytes)) over_budget = true;
    return !over_budget;
  }
};

// Absent names make libhdf5 search a whole group or object header (the readers ask
// for optional datasets and attributes that may be missing).
constexpr const char* kAbsent = "shakelab-probe-absent-name";

void touch_attribute(hid_t obj, const char* name, Walk& w) {
  const Hdf5Api& h = hdf5_api();
  w.note(name);
  w.ok(h.H5Aexists(obj, name));
  const hid_t a = w.ok(h.H5Aopen(obj, name, H5P_DEFAULT));
  if (a < 0) return;
  const hid_t space = h.H5Aget_space(a), type = h.H5Aget_type(a);
  const hssize_t n = space >= 0 ? h.H5Sget_simple_extent_npoints(space) : -1;
  h.H5Aget_storage_size(a);
  if (type >= 0 && n > 0) {
    const H5T_class_t cls = h.H5Tget_class(type);
    const std::size_t size = h.H5Tget_size(type);
    const double count = static_cast<double>(n);
    if ((cls == H5T_INTEGER || cls == H5T_FLOAT) && w.fits(8.0 * count)) {
      // As H5Reader::attr_double / attr_int / attr_doubles and the frame source read them.
      std::vector<double> d(static_cast<std::size_t>(n));
      w.ok(h.H5Aread(a, h.H5T_NATIVE_DOUBLE_g, d.data()));
      std::vector<long long> i(static_cast<std::size_t>(n));
      w.ok(h.H5Aread(a, h.H5T_NATIVE_INT64_g, i.data()));
      std::vector<int> k(static_cast<std::size_t>(n));
      w.ok(h.H5Aread(a, h.H5T_NATIVE_INT_g, k.data()));
    } else if (cls == H5T_STRING) {
      if (h.H5Tis_variable_str(type) > 0) {
        if (w.fits(sizeof(char*) * count)) {
          std::vector<char*> s(static_cast<std::size_t>(n), nullptr);
          if (w.ok(h.H5Aread(a, type, s.data())) >= 0) h.H5Dvlen_reclaim(type, space, H5P_DEFAULT, s.data());
        }
      } else if (w.fits(static_cast<double>(size) * count)) {
        std::vector<char> s(static_cast<std::size_t>(n) * size + 1);
        w.ok(h.H5Aread(a, type, s.data()));
      }
    }
  }
  if (type >= 0) h.H5Tclose(type);
  if (space >= 0) h.H5Sclose(space);
  h.H5Aclose(a);
}

herr_t attribute_cb(hid_t obj, const char* name, const H5A_info_t*, void* data) {
  Walk& w = *static_cast<Walk*>(data);
  touch_attribute(obj, name, w);
  return w.over_budget ? 1 : 0;
}

void touch_dataset(hid_t ds, Walk& w) {
  const Hdf5Api& h = hdf5_api();
  const hid_t space = h.H5Dget_space(ds);
  const int rank = space >= 0 ? h.H5Sget_simple_extent_ndims(space) : -1;
  if (rank > 0 && rank <= H5S_MAX_RANK) {
    hsize_t dims[H5S_MAX_RANK], maxdims[H5S_MAX_RANK];
    h.H5Sget_simple_extent_dims(space, dims, maxdims);
  }
  const hssize_t n = space >= 0 ? h.H5Sget_simple_extent_npoints(space) : -1;
  const hid_t type = h.H5Dget_type(ds);
  if (type >= 0) {
    const H5T_class_t cls = h.H5Tget_class(type);
    const std::size_t size = h.H5Tget_size(type);
    if (cls == H5T_INTEGER) {
      h.H5Tget_sign(type);
      h.H5Tget_order(type);
    }
    // Scalar strings are what H5Reader::read_string reads whole (e.g. the scene).
    if (cls == H5T_STRING && n == 1) {
      if (h.H5Tis_variable_str(type) > 0) {
        char* s = nullptr;
        if (w.ok(h.H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, &s)) >= 0) h.H5Dvlen_reclaim(type, space, H5P_DEFAULT, &s);
      } else if (w.fits(static_cast<double>(size))) {
        std::vector<char> s(size + 1);
        w.ok(h.H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, s.data()));
      }
    }
    h.H5Tclose(type);
  }
  // What ChunkCheck reads before any data: the filter pipeline, the chunk shape and
  // the chunk index (H5Dget_num_chunks walks all of it).
  const hid_t dcpl = h.H5Dget_create_plist(ds);
  if (dcpl >= 0) {
    if (h.H5Pget_layout(dcpl) == H5D_CHUNKED) {
      const int nf = h.H5Pget_nfilters(dcpl);
      for (int i = 0; i < nf; ++i) {
        unsigned flags = 0, config = 0, values[8];
        std::size_t nvalues = 8;
        char name[64];
        h.H5Pget_filter2(dcpl, static_cast<unsigned>(i), &flags, &nvalues, values, sizeof name, name, &config);
      }
      if (rank > 0 && rank <= H5S_MAX_RANK) {
        hsize_t chunk[H5S_MAX_RANK];
        if (h.H5Pget_chunk(dcpl, rank, chunk) == rank) {
          hsize_t chunks = 0, stored = 0;
          w.ok(h.H5Dget_num_chunks(ds, space, &chunks));  // (H5S_ALL is refused by 1.10.8)
          const std::vector<hsize_t> origin(static_cast<std::size_t>(rank), 0);
          w.ok(h.H5Dget_chunk_storage_size(ds, origin.data(), &stored));
        }
      }
    }
    h.H5Pclose(dcpl);
  }
  h.H5Dget_storage_size(ds);
  if (space >= 0) h.H5Sclose(space);
}

void touch_object(const std::string& path, Walk& w) {
  const Hdf5Api& h = hdf5_api();
  w.object = path;
  w.note();
  const hid_t obj = w.ok(h.H5Oopen(w.file, path.c_str(), H5P_DEFAULT));
  if (obj < 0) return;
  H5O_info_t info{};
  if (h.H5Oget_info2(obj, &info, H5O_INFO_BASIC | H5O_INFO_NUM_ATTRS | H5O_INFO_HDR) < 0 ||
      !w.seen.insert(info.addr).second) {
    h.H5Oclose(obj);
    return;
  }
  w.ok(h.H5Aexists(obj, kAbsent));
  w.ok(h.H5Aiterate2(obj, H5_INDEX_NAME, H5_ITER_NATIVE, nullptr, attribute_cb, &w));
  if (!w.over_budget) {  // (else `where` keeps naming the attribute)
    w.note();
    if (info.type == H5O_TYPE_DATASET) {
      touch_dataset(obj, w);
    } else if (info.type == H5O_TYPE_GROUP) {
      H5G_info_t g{};
      w.ok(h.H5Gget_info(obj, &g));
      w.ok(h.H5Lexists(obj, kAbsent, H5P_DEFAULT));
      // The frame source looks through the root group by index (find_stack).
      if (path == "/")
        for (hsize_t i = 0; i < g.nlinks && i < 1024; ++i) {
          char name[256];
          h.H5Lget_name_by_idx(obj, ".", H5_INDEX_NAME, H5_ITER_INC, i, name, sizeof name, H5P_DEFAULT);
          H5O_info_t child{};
          h.H5Oget_info_by_idx2(obj, ".", H5_INDEX_NAME, H5_ITER_INC, i, &child, H5O_INFO_BASIC, H5P_DEFAULT);
        }
    }
  }
  h.H5Oclose(obj);
}

herr_t link_cb(hid_t, const char* name, const H5L_info_t*, void* data) {
  Walk& w = *static_cast<Walk*>(data);
  // Soft and external links are followed by H5Oopen, as the readers' opens follow them.
  touch_object(std::string("/") + name, w);
  return w.over_budget ? 1 : 0;
}

double env_seconds(const char* name, double fallback) {
  if (const char* e = std::getenv(name)) {
    char* end = nullptr;
    const double v = std::strtod(e, &end);
    if (end != e && v > 0 && v < 1e6) return v;
  }
  return fallback;
}

// The child's side: never returns.
[[noreturn]] void child_main(const char* path, char* where, std::size_t where_size, std::size_t memory_bytes) {
  // Report nothing of its own: libhdf5's, ASan's or libFuzzer's output about the
  // damage would land in the user's terminal.
  const int devnull = ::open("/dev/null", O_WRONLY);
  if (devnull >= 0) {
    ::dup2(devnull, STDOUT_FILENO);
    ::dup2(devnull, STDERR_FILENO);
  }
  // A fault ends the child with its signal (not through a handler of the parent's,
  // e.g. a fuzzer's crash dump); an interrupt is the parent's to handle.
  for (int s : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) ::signal(s, SIG_DFL);
  // A sanitizer report in the child ends it with a non-zero status; a fuzzer's death
  // callback (which would save the parent's input as a crash of its own) is dropped.
  if (__sanitizer_set_death_callback != nullptr) __sanitizer_set_death_callback(nullptr);
  for (int s : {SIGINT, SIGTERM, SIGHUP, SIGPIPE}) ::signal(s, SIG_IGN);
  // Memory bound: the address space at the fork plus memory_bytes.
  long pages = 0;
  if (FILE* f = kLimitAddressSpace ? std::fopen("/proc/self/statm", "r") : nullptr) {
    if (std::fscanf(f, "%ld", &pages) != 1) pages = 0;
    std::fclose(f);
  }
  if (pages > 0) {
    const rlim_t vm = static_cast<rlim_t>(pages) * static_cast<rlim_t>(::sysconf(_SC_PAGE_SIZE));
    rlimit rl{};
    if (::getrlimit(RLIMIT_AS, &rl) == 0 && (rl.rlim_cur == RLIM_INFINITY || rl.rlim_cur > vm + memory_bytes)) {
      rl.rlim_cur = vm + memory_bytes;
      ::setrlimit(RLIMIT_AS, &rl);
    }
  }
  int status = 0;
  const Hdf5Api& h = hdf5_api();  // (loaded: the parent forked from inside it)
  try {
    h.H5Eset_auto2(H5E_DEFAULT, child_error_handler, nullptr);
    const hid_t file = h.H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (file >= 0 && !hdf5_walk_metadata(file, memory_bytes, where, where_size)) status = kExitMemory;
  } catch (const std::bad_alloc&) {
    status = kExitMemory;
  } catch (...) {
    status = 1;
  }
  if (g_alloc_failed) status = kExitMemory;
  ::_exit(status);
}

// fork() from inside a libhdf5 callback: the calling thread then holds libhdf5's
// global (recursive) lock, so no other thread is half-way through a libhdf5 call
// whose state the child would inherit. Both processes return from the callback and
// H5Ewalk2 releases the lock in each.
struct ForkData {
  pid_t pid = -1;
  int err = 0;
};
herr_t fork_cb(unsigned n, const H5E_error2_t*, void* data) {
  if (n != 0) return 0;
  auto& d = *static_cast<ForkData*>(data);
  d.pid = ::fork();
  if (d.pid < 0) d.err = errno;
  return 0;
}
pid_t fork_holding_hdf5_lock(int* err) {
  const Hdf5Api& h = hdf5_api();
  ForkData d;
  h.H5open();
  const hid_t stack = h.H5Ecreate_stack();
  if (stack >= 0 &&
      h.H5Epush2(stack, __FILE__, "hdf5_probe", __LINE__, h.H5E_ERR_CLS_g, h.H5E_ARGS_g, h.H5E_BADVALUE_g, "probe") >= 0)
    h.H5Ewalk2(stack, H5E_WALK_UPWARD, fork_cb, &d);
  if (stack >= 0) h.H5Eclose_stack(stack);
  if (d.pid < 0 && d.err == 0) {  // no callback ran: fork plainly
    d.pid = ::fork();
    if (d.pid < 0) d.err = errno;
  }
  *err = d.err;
  return d.pid;
}

// What the kernel says of the child (/proc/PID/stat): its scheduler state and the CPU
// it has used, in clock ticks. `known` is false once the entry cannot be read.
struct ChildProgress {
  bool known = false;
  char state = '?';
  unsigned long long cpu_ticks = 0;
};
ChildProgress child_progress(pid_t pid) {
  ChildProgress p;
  char name[64];
  std::snprintf(name, sizeof name, "/proc/%d/stat", static_cast<int>(pid));
  const int fd = ::open(name, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return p;
  char buf[1024];
  const ssize_t n = ::read(fd, buf, sizeof buf - 1);
  ::close(fd);
  if (n <= 0) return p;
  buf[n] = '\0';
  // "pid (comm) state ppid ... utime stime ...": the command name may hold spaces and
  // parentheses, so the fields are counted from its last ')'. utime and stime are
  // fields 14 and 15, i.e. the 12th and 13th after the state.
  const char* c = std::strrchr(buf, ')');
  if (c == nullptr || c[1] != ' ' || c[2] == '\0') return p;
  p.state = c[2];
  const char* f = c + 3;
  unsigned long long fields[13] = {};
  for (int i = 0; i < 13; ++i) {
    char* end = nullptr;
    fields[i] = std::strtoull(f, &end, 10);
    if (end == f) return p;
    f = end;
  }
  p.cpu_ticks = fields[11] + fields[12];
  p.known = true;
  return p;
}

enum class ChildWait { kEnded, kOutOfTime, kStalled };

// Waits for the child until `deadline`; kEnded when it ended (status in *st). The
// child is watched as it runs: asleep ('S': not runnable, not waiting on the disk) for
// `stall_s` without using any CPU means it is not reading the file but blocked on a
// lock that another thread of this process held at the fork (kStalled; see
// hdf5_probe.hpp), which a fresh fork does not meet again.
ChildWait wait_child(pid_t pid, std::chrono::steady_clock::time_point deadline, double stall_s, int* st) {
  const int pidfd = static_cast<int>(::syscall(SYS_pidfd_open, pid, 0));
  const auto closing = [&](ChildWait w) {
    if (pidfd >= 0) ::close(pidfd);
    return w;
  };
  const auto stall = std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(stall_s));
  auto last_progress = std::chrono::steady_clock::now();
  unsigned long long last_ticks = 0;
  for (;;) {
    const pid_t r = ::waitpid(pid, st, WNOHANG);
    if (r == pid) return closing(ChildWait::kEnded);
    if (r < 0 && errno != EINTR) {
      *st = 0;
      return closing(ChildWait::kEnded);  // not ours to wait for (SIGCHLD ignored): nothing more to learn
    }
    const auto now = std::chrono::steady_clock::now();
    const ChildProgress p = child_progress(pid);
    if (!p.known || p.state != 'S' || p.cpu_ticks != last_ticks) {
      last_progress = now;
      last_ticks = p.cpu_ticks;
    } else if (now - last_progress >= stall) {
      return closing(ChildWait::kStalled);
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now);
    if (left.count() <= 0) return closing(ChildWait::kOutOfTime);
    // Woken when the child ends; otherwise every 100 ms to look at its progress.
    const int wait_ms = static_cast<int>(std::min<long long>(left.count(), 100));
    if (pidfd >= 0) {
      pollfd pf{pidfd, POLLIN, 0};
      ::poll(&pf, 1, wait_ms);
    } else {
      std::this_thread::sleep_for(std::chrono::microseconds(200));  // kernel without pidfd_open
    }
  }
}

}  // namespace

Hdf5ProbeLimits Hdf5ProbeLimits::defaults() {
  Hdf5ProbeLimits l;
  l.time_s = env_seconds("SHAKELAB_HDF5_PROBE_S", l.time_s);
  l.stall_s = env_seconds("SHAKELAB_HDF5_PROBE_STALL_S", l.stall_s);
  return l;
}

bool hdf5_walk_metadata(hid_t file, std::size_t memory_bytes, char* where, std::size_t where_size) {
  const Hdf5Api& h = hdf5_api();
  Walk w;
  w.file = file;
  w.memory_bytes = memory_bytes;
  w.where = where;
  w.where_size = where_size;
  hsize_t file_bytes = 0;
  h.H5Fget_filesize(file, &file_bytes);  // as ChunkCheck asks
  touch_object("/", w);
  if (!w.over_budget) w.ok(h.H5Lvisit(file, H5_INDEX_NAME, H5_ITER_NATIVE, link_cb, &w));
  return !w.over_budget;
}

void hdf5_probe(const std::string& path, const Hdf5ProbeLimits& limits) {
  // The thread that loads libhdf5 in the background must have ended before the fork:
  // it may still be freeing what it used once the library is loaded (hdf5_handle.hpp).
  hdf5_preload_join();
  // What the child was reading when it stopped, shared with it.
  constexpr std::size_t kWhere = 512;
  void* shared = ::mmap(nullptr, kWhere, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (shared == MAP_FAILED)
    throw Error("cannot check HDF5 file '" + path + "' before reading it: mmap: " + std::strerror(errno));
  char* where = static_cast<char*>(shared);
  const auto unmap = [&] { ::munmap(shared, kWhere); };
  const int tries = std::max(1, limits.tries);
  int st = 0;
  ChildWait outcome = ChildWait::kEnded;
  for (int attempt = 1; attempt <= tries; ++attempt) {
    where[0] = '\0';
    const auto start = std::chrono::steady_clock::now();
    int err = 0;
    const pid_t pid = fork_holding_hdf5_lock(&err);
    if (pid == 0) child_main(path.c_str(), where, kWhere, limits.memory_bytes);
    if (pid < 0) {
      unmap();
      throw Error("cannot check HDF5 file '" + path + "' before reading it: fork: " + std::strerror(err));
    }
    const auto deadline = start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                      std::chrono::duration<double>(limits.time_s));
    outcome = wait_child(pid, deadline, limits.stall_s, &st);
    if (outcome != ChildWait::kEnded) {
      ::kill(pid, SIGKILL);
      while (::waitpid(pid, &st, 0) < 0 && errno == EINTR) {
      }
    }
    if (outcome != ChildWait::kStalled) break;
  }
  const std::string at = where[0] != '\0' ? std::string(" at ") + std::string(where, ::strnlen(where, kWhere)) : "";
  unmap();
  char seconds[32];
  if (outcome == ChildWait::kStalled) {
    // Not the file's fault as far as anyone can tell: say so rather than "damaged".
    std::snprintf(seconds, sizeof seconds, "%g s", limits.stall_s);
    throw Error("cannot check HDF5 file '" + path + "' before reading it: the checking process stopped (asleep, no CPU used for " +
                seconds + ") in each of " + std::to_string(tries) + " tries" + at +
                ": a file system that does not answer, a file that is not a regular file, or a lock held by another "
                "thread at each fork (SHAKELAB_HDF5_PROBE_STALL_S sets the wait)");
  }
  const std::string head = "damaged HDF5 file '" + path + "': libhdf5 ";
  std::snprintf(seconds, sizeof seconds, "%g s", limits.time_s);
  if (outcome == ChildWait::kOutOfTime)
    throw Error(head + "did not finish reading its object headers within " + seconds + at +
                " (killed; SHAKELAB_HDF5_PROBE_S sets the limit)");
  if (WIFSIGNALED(st))
    throw Error(head + "failed reading its object headers (signal " + std::to_string(WTERMSIG(st)) + ": " +
                ::strsignal(WTERMSIG(st)) + ")" + at);
  if (WIFEXITED(st) && WEXITSTATUS(st) == kExitMemory)
    throw Error(head + "needs more than " + std::to_string(limits.memory_bytes >> 20) +
                " MiB of memory to read its object headers" + at);
  if (WIFEXITED(st) && WEXITSTATUS(st) != 0)
    throw Error(head + "failed reading its object headers (the checking process exited with status " +
                std::to_string(WEXITSTATUS(st)) + ")" + at);
}

H5Id hdf5_open_read(const std::string& path) {
  hdf5_quiet();
  hdf5_probe(path);
  return H5Id(h5_check(hdf5_api().H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "H5Fopen"));
}

}  // namespace shakelab::core
