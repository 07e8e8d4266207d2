// Start-up (issue 14): libhdf5 and its ~40 dependent libraries are loaded on first
// use (libvision/core/include/shakelab/core/hdf5_api.hpp), so `--help` and commands
// that touch no HDF5 file never load them; a command that writes HDF5 does; and a
// library that cannot be loaded is a clear error naming it, with no output left.
// The loader's own trace (glibc's LD_DEBUG=files) tells which libraries a run loads.
// Session 7: a PNG needs only the PNG module (libpng, zlib), a TIFF only the TIFF
// module (libtiff and its codecs), neither the codec module; and a command that will
// write an .h5 file loads libhdf5 on a background thread right after the image
// module its inputs need, not before it.
// Session 8: the main heap is in transparent huge pages where the kernel offers them
// (build_app), and that changes no output.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "app.hpp"
#include "shakelab/vision/media.hpp"
#include "test_support.hpp"

namespace shakelab {
namespace {

// Runs the CLI with one environment variable set for it (and for the shell that
// starts it: the shell loads no HDF5).
test::CommandResult run_with_env(const char* var, const std::string& value, const std::vector<std::string>& args) {
  setenv(var, value.c_str(), 1);
  const auto r = test::run_cli(args);
  unsetenv(var);
  return r;
}

bool loader_trace_works(const std::string& trace) { return trace.find("libc.so") != std::string::npos; }

TEST(StartUp, HelpLoadsNoHdf5) {
  for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{
           {"--help"}, {"piv", "--help"}, {"simulate", "--help"}, {"symmetry", "--help"}}) {
    const auto r = run_with_env("LD_DEBUG", "files", args);
    EXPECT_EQ(r.exit_code, 0) << args.front() << "\n" << r.output;
    if (!loader_trace_works(r.output)) GTEST_SKIP() << "LD_DEBUG=files gives no loader trace here (not glibc?)";
    EXPECT_EQ(r.output.find("libhdf5"), std::string::npos) << args.front() << " loaded libhdf5";
    EXPECT_EQ(r.output.find("libcurl"), std::string::npos) << args.front() << " loaded libcurl (libhdf5's)";
  }
}

TEST(StartUp, Hdf5IsLoadedWhenAFileNeedsIt) {
  const auto dir = test::scratch_dir();
  const std::string base = (dir / "pair").string();
  ASSERT_EQ(test::run_cli({"piv-synth", "-o", base, "--width", "64", "--height", "64", "--flow", "uniform"}).exit_code, 0);
  const auto r = run_with_env("LD_DEBUG", "files",
                              {"piv", base + "_a.png", base + "_b.png", "-o", (dir / "f.h5").string(), "-q",
                               "--threads", "1", "--no-pictures"});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  if (!loader_trace_works(r.output)) GTEST_SKIP() << "LD_DEBUG=files gives no loader trace here (not glibc?)";
  // Loaded with dlopen by shakelab (not at start-up as a dependency of the program).
  const auto at = r.output.find("file=libhdf5");
  ASSERT_NE(at, std::string::npos) << "the .h5 output did not load libhdf5";
  EXPECT_NE(r.output.find("dynamically loaded by", at), std::string::npos) << r.output.substr(at, 300);
  EXPECT_TRUE(std::filesystem::exists(dir / "f.h5"));
}

TEST(StartUp, AnUnloadableHdf5LibraryIsAClearError) {
  const auto dir = test::scratch_dir();
  const std::string base = (dir / "pair").string();
  ASSERT_EQ(test::run_cli({"piv-synth", "-o", base, "--width", "64", "--height", "64", "--flow", "uniform"}).exit_code, 0);
  const std::string missing = (dir / "no-such-libhdf5.so.103").string();
  const auto before = test::list_dir(dir);
  const auto r = run_with_env("SHAKELAB_HDF5_LIBRARY", missing,
                              {"piv", base + "_a.png", base + "_b.png", "-o", (dir / "f.h5").string(), "-q",
                               "--threads", "1", "--no-pictures"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("cannot load the HDF5 library"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(missing), std::string::npos) << r.output;  // the file tried, with dlopen's reason
  EXPECT_EQ(r.output.find("internal error"), std::string::npos) << r.output;
  EXPECT_EQ(test::list_dir(dir), before) << "output left behind";
}

// Where the loader's trace first names a file called `name`, or beginning so
// ("file=libpng16.so.16" or "file=/dir/libpng16.so.16" for "libpng16.so"), npos if
// it never does.
std::size_t mapped_at(const std::string& trace, const std::string& name) {
  for (std::size_t at = trace.find("file="); at != std::string::npos; at = trace.find("file=", at + 1)) {
    const std::size_t end = trace.find_first_of(" \n", at);
    const std::string file = trace.substr(at + 5, end == std::string::npos ? std::string::npos : end - at - 5);
    const std::string base = file.substr(file.rfind('/') == std::string::npos ? 0 : file.rfind('/') + 1);
    if (base.compare(0, name.size(), name) == 0) return at;
  }
  return std::string::npos;
}

std::vector<std::string> one_pair(const std::string& a, const std::string& b, const std::string& out) {
  return {"piv", a, b, "-o", out, "-q", "--threads", "1", "--no-pictures"};
}

TEST(StartUp, APngPairLoadsNoTiffAndNoCodecModule) {
  const auto dir = test::scratch_dir();
  const std::string base = (dir / "pair").string();
  ASSERT_EQ(test::run_cli({"piv-synth", "-o", base, "--width", "64", "--height", "64", "--flow", "uniform"}).exit_code, 0);
  const auto r = run_with_env("LD_DEBUG", "files", one_pair(base + "_a.png", base + "_b.png", (dir / "f.h5").string()));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  if (!loader_trace_works(r.output)) GTEST_SKIP() << "LD_DEBUG=files gives no loader trace here (not glibc?)";
  if (!shakelab::vision::media::imageio_available()) GTEST_SKIP() << "libshakelab_imageio.so not found";
  EXPECT_NE(mapped_at(r.output, "libshakelab_imageio.so"), std::string::npos) << "the PNG module was not used";
  EXPECT_NE(mapped_at(r.output, "libpng16.so"), std::string::npos);
  for (const char* lib : {"libtiff.so", "libshakelab_tiffio.so", "libshakelab_media.so", "libjpeg.so", "libwebp.so",
                          "libLerc.so", "libjbig.so"})
    EXPECT_EQ(mapped_at(r.output, lib), std::string::npos) << "a PNG pair loaded " << lib;
}

TEST(StartUp, ATiffPairLoadsTheTiffModuleNotTheCodecModule) {
  if (!shakelab::vision::media::tiffio_available()) GTEST_SKIP() << "libshakelab_tiffio.so not found";
  const auto dir = test::scratch_dir();
  // Two 64x64 8-bit grey TIFFs of a shifted pattern (written by the codec module in
  // this test process; the CLI run below is another process).
  cv::Mat a(64, 64, CV_8UC1), b(64, 64, CV_8UC1);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      a.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>((x * 37 + y * 91 + (x * y) % 13) % 251);
      b.at<std::uint8_t>(y, x) = a.at<std::uint8_t>(y, (x + 63) % 64);
    }
  const std::string pa = (dir / "a.tif").string(), pb = (dir / "b.tif").string();
  ASSERT_TRUE(shakelab::vision::media::imwrite(pa, a));
  ASSERT_TRUE(shakelab::vision::media::imwrite(pb, b));
  const auto r = run_with_env("LD_DEBUG", "files", one_pair(pa, pb, (dir / "f.h5").string()));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  if (!loader_trace_works(r.output)) GTEST_SKIP() << "LD_DEBUG=files gives no loader trace here (not glibc?)";
  EXPECT_NE(mapped_at(r.output, "libshakelab_tiffio.so"), std::string::npos) << "the TIFF module was not used";
  EXPECT_NE(mapped_at(r.output, "libtiff.so"), std::string::npos);
  EXPECT_EQ(mapped_at(r.output, "libshakelab_media.so"), std::string::npos) << "a grey TIFF pair loaded the codec module";
  EXPECT_EQ(mapped_at(r.output, "libshakelab_imageio.so"), std::string::npos) << "a TIFF pair loaded the PNG module";
}

// libhdf5 is loaded (on the prefetch thread) only after the image module the inputs
// need: the loader runs one dlopen at a time, and the other order would make the
// first image read wait for libhdf5's ~40 libraries.
TEST(StartUp, Hdf5IsLoadedAfterTheImageModule) {
  if (!shakelab::vision::media::imageio_available()) GTEST_SKIP() << "libshakelab_imageio.so not found";
  const auto dir = test::scratch_dir();
  const std::string base = (dir / "pair").string();
  ASSERT_EQ(test::run_cli({"piv-synth", "-o", base, "--width", "64", "--height", "64", "--flow", "uniform"}).exit_code, 0);
  for (int run = 0; run < 3; ++run) {  // the order is fixed by the thread's code, not by timing
    const auto r = run_with_env("LD_DEBUG", "files", one_pair(base + "_a.png", base + "_b.png", (dir / "f.h5").string()));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    if (!loader_trace_works(r.output)) GTEST_SKIP() << "LD_DEBUG=files gives no loader trace here (not glibc?)";
    const auto png = mapped_at(r.output, "libshakelab_imageio.so"), h5 = mapped_at(r.output, "libhdf5");
    ASSERT_NE(png, std::string::npos);
    ASSERT_NE(h5, std::string::npos);
    EXPECT_LT(png, h5) << "libhdf5 was loaded before the PNG module";
  }
}

// The VmFlags line of the mapping of this process that holds `p` ("" if none).
std::string vm_flags_of(const void* p) {
  const auto at = reinterpret_cast<std::uintptr_t>(p);
  std::ifstream smaps("/proc/self/smaps");
  bool inside = false;
  for (std::string line; std::getline(smaps, line);) {
    unsigned long long lo = 0, hi = 0;
    char dash = 0;
    std::istringstream head(line);
    if (head >> std::hex >> lo >> dash >> hi && dash == '-' && line.find(':') > line.find(' ')) {
      inside = lo <= at && at < hi;
    } else if (inside && line.rfind("VmFlags:", 0) == 0) {
      return line;
    }
  }
  return "";
}

std::string slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// In a fresh process (gtest's "threadsafe" death-test style re-executes this test
// binary for the statement), after build_app, a block carved from the heap lies in a
// mapping marked for huge pages ("hg"), and with SHAKELAB_NO_HUGEPAGES=1 it does not.
// Whether the kernel then backs it with 2 MiB pages depends on free memory, so that
// is not asserted; the marking is what build_app controls.
TEST(StartUp, TheHeapIsMarkedForHugePagesWhereTheKernelOffersThem) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "the sanitizer's allocator is not glibc's heap";
#endif
  std::ifstream thp("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string mode;
  std::getline(thp, mode);
  if (mode.empty() || mode.find("[never]") != std::string::npos)
    GTEST_SKIP() << "transparent huge pages are off here ('" << mode << "')";
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const auto heap_block_is_marked = [] {
    CLI::App app;
    tools::AppFlags flags;
    tools::build_app(app, flags, "piv");
    std::vector<char> block(std::size_t{8} << 20, 1);  // below M_MMAP_THRESHOLD: from the heap's top
    std::exit(vm_flags_of(block.data()).find(" hg") != std::string::npos ? 0 : 1);
  };
  EXPECT_EXIT(heap_block_is_marked(), ::testing::ExitedWithCode(0), "") << "the heap is not marked MADV_HUGEPAGE";
  setenv("SHAKELAB_NO_HUGEPAGES", "1", 1);
  EXPECT_EXIT(heap_block_is_marked(), ::testing::ExitedWithCode(1), "") << "SHAKELAB_NO_HUGEPAGES=1 was ignored";
  unsetenv("SHAKELAB_NO_HUGEPAGES");
}

// The same one-pair run (picture and CSV included) with the heap in huge pages and in
// 4 KiB pages writes the same picture and the same vectors.
TEST(StartUp, HugePagesChangeNoOutput) {
  const auto dir = test::scratch_dir();
  const std::string base = (dir / "pair").string();
  ASSERT_EQ(test::run_cli({"piv-synth", "-o", base, "--width", "128", "--height", "128", "--flow", "rolls"}).exit_code,
            0);
  for (const char* off : {"0", "1"}) {
    const auto out = dir / (std::string("f") + off + ".h5");
    const auto r = run_with_env("SHAKELAB_NO_HUGEPAGES", off,
                                {"piv", base + "_a.png", base + "_b.png", "-o", out.string(), "-q", "--threads", "1"});
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  const std::string png0 = slurp(dir / "f0.png"), png1 = slurp(dir / "f1.png");
  ASSERT_GT(png0.size(), 1000u);
  EXPECT_EQ(png0, png1) << "the pictures differ";
  // The CSV's first line is the command line (which names the output).
  auto body = [](const std::string& csv) { return csv.substr(csv.find('\n') + 1); };
  const std::string csv0 = slurp(dir / "f0.csv"), csv1 = slurp(dir / "f1.csv");
  ASSERT_GT(csv0.size(), 1000u);
  EXPECT_EQ(body(csv0), body(csv1)) << "the vectors differ";
}

// `shakelab COMMAND ...` registers only COMMAND (tools/app.hpp): its options, help
// and flags are those of the full command line, for every command; a name that is
// no command gets every command.
TEST(StartUp, OneCommandRegisteredAsInTheFullCommandLine) {
  CLI::App full;
  tools::AppFlags full_flags;
  tools::build_app(full, full_flags);
  const auto all = full.get_subcommands([](CLI::App*) { return true; });
  ASSERT_GE(all.size(), 17u);
  for (const CLI::App* want : all) {
    const std::string name = want->get_name();
    CLI::App one;
    tools::AppFlags flags;
    tools::build_app(one, flags, name.c_str());
    const auto named = one.get_subcommands([&name](CLI::App* s) { return s->get_name() == name; });
    ASSERT_EQ(named.size(), 1u) << name;
    const CLI::App* got = named.front();
    EXPECT_LE(one.get_subcommands([](CLI::App*) { return true; }).size(), 2u) << name << ": more than its own";
    EXPECT_EQ(got->help(), want->help()) << name;
    EXPECT_EQ(got->get_options().size(), want->get_options().size()) << name;
  }
  CLI::App typo;
  tools::AppFlags flags;
  tools::build_app(typo, flags, "pvi");
  EXPECT_EQ(typo.get_subcommands([](CLI::App*) { return true; }).size(), all.size());
  CLI::App help;
  tools::build_app(help, flags, "--help");
  EXPECT_EQ(help.help(), full.help());
}

}  // namespace
}  // namespace shakelab
