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
//
// `command`: the program's first argument (argv[1]; null or anything else: all
// commands). When it names a command, only that command is registered: building the
// options of all 16 commands is ~5 % of a one-pair `piv` (issue 14, start-up), and a
// command's options, help and checks do not depend on the others. `--help`, a typo
// or no argument get every command, as before.
void build_app(CLI::App& app, AppFlags& flags, const char* command = nullptr);

// What runs after parsing and before the subcommand's callback: log silencing
// unless --verbose, --overwrite-partial, and the path checks (guard.hpp).
void before_command(CLI::App& app, const AppFlags& flags);

}  // namespace shakelab::tools
