#pragma once
// The one table of exit codes, used by every command (main.cpp maps each failure
// kind to it; docs/formats.md "Exit codes" lists it for scripts).
namespace shakelab::tools {

enum ExitCode : int {
  kExitOk = 0,            // done; outputs committed
  kExitError = 1,         // bad input file, option value, scene, or an I/O failure (disk full, read-only)
  kExitUsage = 2,         // the command line does not parse: unknown flag, missing or malformed argument
  kExitInternal = 3,      // an unexpected exception (a bug): please report with the command line
  kExitInterrupted = 130  // SIGINT/SIGTERM: partial outputs kept as *.partial (attribute complete=0)
};

}  // namespace shakelab::tools
