// The probe that reads an HDF5 file's metadata in a child process before shakelab
// opens it (hdf5_probe.hpp): sound files pass and open, files libhdf5 cannot open
// at all are left to the caller's own message, and a child that runs past its time
// or memory bound is reported naming the file. (Children that crash inside libhdf5
// are tested through the CLI on the fuzzer's inputs: tests/tools/guard_test.cpp.)
#include "shakelab/core/hdf5_probe.hpp"

#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <thread>
#include <vector>

#include "shakelab/core/error.hpp"
#include "shakelab/core/hdf5_io.hpp"
#include "test_support.hpp"

namespace shakelab::core {
namespace {

std::string sound_file(const std::string& name) {
  const std::string path = (test::scratch_dir() / name).string();
  H5Writer w(path);
  w.write_provenance({"test", "", 0});
  std::vector<double> x(1000, 1.5);
  w.write("/sim/x", x, {{"units", std::string("m")}, {"n", std::int64_t{3}}});
  w.write_string("/sim/scene", "[box]\nlength_d = 10\n");
  H5Appender<std::uint8_t> a(w, "/frames", {8, 8}, {{"fps", 100.0}}, 1);
  std::vector<std::uint8_t> f(64, 7);
  for (int k = 0; k < 5; ++k) a.append(f.data());
  w.close();
  return path;
}

TEST(Hdf5Probe, SoundFilePassesAndOpens) {
  const auto path = sound_file("sound.h5");
  EXPECT_NO_THROW(hdf5_probe(path));
  const H5Id f = hdf5_open_read(path);
  EXPECT_TRUE(hdf5_path_exists(f.get(), "/sim/x"));
  // The walk itself, in this process: every object reachable, nothing over budget.
  char where[256] = {};
  EXPECT_TRUE(hdf5_walk_metadata(f.get(), std::size_t{1} << 20, where, sizeof where));
}

TEST(Hdf5Probe, FilesLibhdf5CannotOpenAreLeftToTheCaller) {
  const auto dir = test::scratch_dir();
  std::ofstream(dir / "text.h5") << "not HDF5 at all\n";
  EXPECT_NO_THROW(hdf5_probe((dir / "text.h5").string()));
  EXPECT_NO_THROW(hdf5_probe((dir / "missing.h5").string()));
  // ... whose open then fails with its own reason.
  EXPECT_THROW(H5Reader((dir / "text.h5").string()), Error);
}

// The time limit: a child still busy when it runs out is killed and the file named.
// The child must not be able to finish first: a sound file with a microsecond limit
// did finish first once on a loaded machine (the parent was not scheduled again until
// the child had ended), so the child here opens a FIFO with no writer, which blocks
// for ever, and the stall check (which would fire first) is set beyond the limit.
TEST(Hdf5Probe, ChildPastItsTimeLimitIsKilledAndReported) {
  const std::string path = (test::scratch_dir() / "slow.h5").string();
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0);
  Hdf5ProbeLimits l;
  l.time_s = 0.2;
  l.stall_s = 60;
  try {
    hdf5_probe(path, l);
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("damaged HDF5 file '" + path + "'"), std::string::npos) << m;
    EXPECT_NE(m.find("did not finish reading its object headers within 0.2 s"), std::string::npos) << m;
  }
}

// An attribute of 1 Mi doubles (8 MiB, dense attribute storage) against a 2 MiB
// bound: refused before anything that large is allocated, in the child or here.
TEST(Hdf5Probe, MetadataLargerThanTheMemoryBoundIsReported) {
  const std::string path = (test::scratch_dir() / "big_attr.h5").string();
  {
    const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
    H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
    const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
    ASSERT_GE(file, 0);
    const hid_t gcpl = H5Pcreate(H5P_GROUP_CREATE);
    H5Pset_attr_phase_change(gcpl, 0, 0);  // dense: attributes beyond 64 KiB
    const hid_t g = H5Gcreate2(file, "/g", H5P_DEFAULT, gcpl, H5P_DEFAULT);
    const hsize_t n = hsize_t{1} << 20;
    const hid_t space = H5Screate_simple(1, &n, nullptr);
    const hid_t a = H5Acreate2(g, "big", H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(a, 0);
    std::vector<double> v(n, 2.0);
    ASSERT_GE(H5Awrite(a, H5T_NATIVE_DOUBLE, v.data()), 0);
    H5Aclose(a);
    H5Sclose(space);
    H5Gclose(g);
    H5Pclose(gcpl);
    H5Fclose(file);
    H5Pclose(fapl);
  }
  Hdf5ProbeLimits l;
  l.memory_bytes = std::size_t{2} << 20;
  try {
    hdf5_probe(path, l);
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("damaged HDF5 file '" + path + "'"), std::string::npos) << m;
    EXPECT_NE(m.find("needs more than 2 MiB of memory to read its object headers at /g"),
              std::string::npos)
        << m;
  }
  // With the default bound the same file is fine.
  EXPECT_NO_THROW(hdf5_probe(path));
}

// A child that sleeps without using CPU is not reading the file: it is forked again,
// and when every try stalls the error says the check could not be made, not that the
// file is damaged. A FIFO with no writer is the one input on which opening blocks for
// ever in a sleeping state, so it stands in for a child blocked on a lock.
TEST(Hdf5Probe, ChildAsleepWithoutCpuIsForkedAgainThenReportedNotAsDamage) {
  const std::string path = (test::scratch_dir() / "fifo.h5").string();
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0);
  Hdf5ProbeLimits l;
  l.stall_s = 0.3;  // far below the 20 s time limit: which limit fired shows in the message
  l.tries = 2;
  try {
    hdf5_probe(path, l);
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("cannot check HDF5 file '" + path + "'"), std::string::npos) << m;
    EXPECT_NE(m.find("no CPU used for 0.3 s) in each of 2 tries"), std::string::npos) << m;
    EXPECT_EQ(m.find("damaged"), std::string::npos) << m;
  }
}

// Another thread allocating while the probe forks (as a movie's decoding thread
// does): with GCC 12's AddressSanitizer about 2 children in 100 block in their first
// malloc on a lock that thread held (hdf5_probe.hpp). Each such child is forked
// again, so every probe of a sound file passes. The race cannot be forced: in five
// runs of this test under ASan with the retry switched off (tries = 1) none of the 100
// children blocked, so this test shows that probing beside a busy thread works, and
// the retry itself is shown on the FIFO above. (In a plain build glibc's malloc takes
// its locks around fork() and nothing blocks.)
TEST(Hdf5Probe, AThreadAllocatingAtTheForkDoesNotFailASoundFile) {
  const auto path = sound_file("busy.h5");
  std::atomic<bool> stop{false};
  std::thread busy([&stop] {
    std::vector<void*> blocks;
    unsigned seed = 1;
    while (!stop.load(std::memory_order_relaxed)) {
      for (int i = 0; i < 256; ++i) {
        seed = seed * 1103515245u + 12345u;
        blocks.push_back(std::malloc(16 + (seed >> 16) % 40000));  // many size classes
      }
      for (void* b : blocks) std::free(b);
      blocks.clear();
    }
  });
  Hdf5ProbeLimits l;
  l.stall_s = 0.5;
  int failures = 0;
  std::string first;
  for (int k = 0; k < 20; ++k) {
    try {
      hdf5_probe(path, l);
    } catch (const Error& e) {
      if (failures++ == 0) first = e.what();
    }
  }
  stop = true;
  busy.join();
  EXPECT_EQ(failures, 0) << first;
}

}  // namespace
}  // namespace shakelab::core
