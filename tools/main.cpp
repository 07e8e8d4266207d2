// shakelab: one command-line program, one subcommand per task. Each subcommand
// lives in its own cmd_*.cpp and registers itself in common.hpp's list.
//
// What every command inherits from here (issue 15): numeric options refuse
// inf/nan/absurd values, paths are checked before any work (outputs never an input
// nor each other, their directories writable), --overwrite-partial and --verbose,
// third-party log lines silenced unless --verbose, and one exit-code table
// (exit_codes.hpp) for every outcome, argument-parser errors included.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <new>
#include <opencv2/core.hpp>

#include "app.hpp"
#include "cli_names.hpp"
#include "common.hpp"
#include "shakelab/core/output_file.hpp"
#include "shakelab/tools/exit_codes.hpp"
#include "shakelab/tools/interrupt.hpp"
#include "shakelab/vision/error.hpp"
#include "shakelab/vision/hdf5_io.hpp"

namespace {

// Failing runs leave with _Exit: after a failed write HDF5's own atexit close of an
// abandoned file can crash or loop ("infinite loop closing library"); outputs were
// already removed or kept by their destructors during unwinding.
[[noreturn]] void leave(int code) {
  std::fflush(stdout);
  std::fflush(stderr);
  std::_Exit(code);
}

[[noreturn]] void report(const char* what, const std::string& message, int code) {
  std::fprintf(stderr, "shakelab: %s: %s\n", what, message.c_str());
  leave(code);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace shakelab;
  tools::set_command_line(argc, argv);
  CLI::App app;
  tools::AppFlags flags;
  tools::build_app(app, flags, argc > 1 ? argv[1] : nullptr);  // only the command named (app.hpp)
  tools::install_interrupt_handler();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ValidationError& e) {
    // A value the option refuses (out of range, not finite): an options error, like
    // the ones the libraries' validate() report.
    app.exit(e);
    leave(tools::kExitError);
  } catch (const CLI::ConversionError& e) {
    app.exit(e);
    leave(tools::kExitError);
  } catch (const CLI::ParseError& e) {
    // --help and --version are "errors" with code 0; every other parse error is usage.
    const int code = app.exit(e);
    if (code == 0) return tools::kExitOk;
    leave(tools::kExitUsage);
  } catch (const Interrupted&) {
    std::fprintf(stderr, "shakelab: interrupted; partial results kept as *.partial where noted\n");
    leave(tools::kExitInterrupted);
  } catch (const Error& e) {
    // Library messages name option fields; the user typed flags (cli_names.hpp).
    report("error", tools::to_cli_terms(e.what()), tools::kExitError);
  } catch (const core::Hdf5Exception& e) {
    report("error", "HDF5: " + core::hdf5_failure(e, ""), tools::kExitError);
  } catch (const cv::Exception& e) {
    report("error", std::string("OpenCV: ") + e.what(), tools::kExitError);
  } catch (const std::bad_alloc&) {
    report("error", "out of memory (the options ask for more memory than this machine has)",
                  tools::kExitError);
  } catch (const std::filesystem::filesystem_error& e) {
    report("error", e.what(), tools::kExitError);
  } catch (const std::exception& e) {
    report("internal error", e.what(), tools::kExitInternal);
  } catch (...) {
    report("internal error", "unknown exception", tools::kExitInternal);
  }
  return tools::kExitOk;
}
