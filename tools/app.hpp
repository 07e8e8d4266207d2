#pragma once
// The shakelab command line as one CLI::App, built in one place so that main and the
// tests (the table-driven option checks of issue 15) see the same options.
#include <CLI/CLI.hpp>

namespace shakelab::tools {

struct AppFlags {
  bool overwrite_partial = false;  // --overwrite-partial (every subcommand)
  bool verbose = false;            // --verbose (every subcommand)
};

// Registers every subcommand, the flags every command has, and the guards every
// command inherits (guard.hpp): numeric options refuse inf/nan/absurd values, and,
// after parsing but before a command runs, before_command() checks the paths.
void build_app(CLI::App& app, AppFlags& flags);

// What runs after parsing and before the subcommand's callback: log silencing
// unless --verbose, --overwrite-partial, and the path checks (guard.hpp).
void before_command(CLI::App& app, const AppFlags& flags);

}  // namespace shakelab::tools
