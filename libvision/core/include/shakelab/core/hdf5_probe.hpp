#pragma once
// A guard against libhdf5 crashing on damaged files (issue 15; tests/fuzz/known/).
//
// Debian 12's libhdf5 (1.10.8) segfaults or uses freed memory while it iterates the
// messages of a damaged object header (H5O__msg_iterate_real, reached from H5Oopen,
// H5Aexists, ...), and may ask malloc for gigabytes on a hostile size. No check in
// shakelab's own code can stop that: the fault is inside the library, on the first
// call that touches the damaged header. So before a file is opened for reading, a
// forked child process opens it and walks all of its metadata the way a reader can
// touch it (hdf5_walk_metadata); only when the child finishes cleanly does the
// calling process open the file. A child that dies by a signal, runs past a time
// limit, needs more memory than a bound, or exits non-zero (an ASan report) turns
// into a shakelab::Error naming the file and the object being read:
//   damaged HDF5 file 'x.h5': libhdf5 failed reading its object headers
//   (signal 11: Segmentation fault) at /checkpoint/r, attribute 'units'
//
// Scope: metadata only (links, object headers, attributes with their values,
// dataset shapes, types, creation properties and chunk indexes): the data itself is
// read by the caller, compressed chunks through ChunkCheck (hdf5_chunks.hpp). The
// walk visits every object of the file rather than a list of names, so it cannot
// drift from what the readers open: a reader that starts reading a new dataset or
// attribute is covered without touching this file.
//
// Fork safety: the child is forked from inside a libhdf5 callback, i.e. while the
// calling thread holds libhdf5's global lock (Debian's build is thread-safe), so no
// other thread is inside libhdf5 and the child inherits consistent library state.
// The child only calls libhdf5, malloc and write-free system calls, never returns
// into the caller (it leaves with _exit, so no atexit handler, HDF5 close or
// sanitizer leak check runs in it), and has stderr on /dev/null.
// Other threads may be allocating at the fork (a movie's decoding thread, the
// background load of libhdf5). glibc's malloc takes its locks around fork(), but
// GCC 12's AddressSanitizer allocator does not (libasan 8 has no fork interceptor):
// a child forked while another thread holds one of its locks blocks in its first
// malloc for ever (seen once in CI; 2 children in 100 beside a thread allocating in a
// loop, docs/formats.md). The parent therefore watches the
// child: asleep without using CPU for `stall_s` it is killed and forked again, up to
// `tries` times; only then is it reported, and not as damage. The background loader
// is joined before the fork (hdf5_preload_join).
// Cost: one fork and a metadata walk, about 12 ms of CPU (mostly the child's page
// faults) and 30-70 ms of wall time on a loaded 2-core machine, against 0.1 ms for the
// open alone (docs/benchmarks.md, "Damaged-HDF5 probe"): once per input file opened.
#include "shakelab/core/hdf5_handle.hpp"

#include <cstddef>
#include <string>

namespace shakelab::core {

struct Hdf5ProbeLimits {
  // Wall-clock limit of the child; past it the child is killed (SIGKILL). Default 20 s
  // or the environment variable SHAKELAB_HDF5_PROBE_S.
  double time_s = 20.0;
  // Memory the child may map beyond what the parent had at the fork (RLIMIT_AS), and
  // the largest attribute or string value the walk reads. Under ASan only the latter:
  // ASan's allocator blocks instead of failing when the address space runs out.
  std::size_t memory_bytes = std::size_t{512} << 20;
  // A child asleep ('S' in /proc) for this long without using any CPU is not reading
  // the file (a walk of a local file never sleeps that long: it is running or waiting
  // on the disk) and is forked again, up to `tries` children in all. Default 2 s or
  // SHAKELAB_HDF5_PROBE_STALL_S.
  double stall_s = 2.0;
  int tries = 3;
  static Hdf5ProbeLimits defaults();
};

// Walks the metadata of an open file (see above). libhdf5's errors are ignored: the
// reader reports them as shakelab::Error later; what matters here is whether the
// library survives the walk. `where` (may be null) receives, NUL-terminated, the
// object being read, for messages. Returns false when the file asks for more memory
// than `memory_bytes` (an attribute or string declaring more, or libhdf5 reporting an
// allocation failure).
bool hdf5_walk_metadata(hid_t file, std::size_t memory_bytes, char* where, std::size_t where_size);

// Runs hdf5_walk_metadata on `path` in a child process; throws shakelab::Error
// ("damaged HDF5 file '...': ...") when it fails as described above, or ("cannot
// check HDF5 file '...'") when every child stalled. A file that
// libhdf5 cannot open at all (missing, not HDF5, locked by a writer) passes: the
// caller's own open reports that with its reason.
void hdf5_probe(const std::string& path, const Hdf5ProbeLimits& limits = Hdf5ProbeLimits::defaults());

// hdf5_probe, then the file opened read-only. The one way shakelab opens HDF5 input
// (H5Reader, HDF5 frame stacks, simulation files and checkpoints). Throws
// shakelab::Error from the probe (or when libhdf5 cannot be loaded), Hdf5Exception
// from the open.
H5Id hdf5_open_read(const std::string& path);

}  // namespace shakelab::core
