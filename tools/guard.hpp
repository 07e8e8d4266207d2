#pragma once
// Checks every command inherits before its work starts (issue 15), applied in
// main.cpp to whichever subcommand was parsed, so that a new command gets them by
// registering its options with the usual names:
//  * numbers: every numeric option refuses inf, nan and magnitudes above
//    kMaxOptionMagnitude (add_numeric_guards; per-option rules stay in the
//    libraries' Options::validate);
//  * paths: outputs (-o and the side outputs of path_roles) must not resolve to an
//    input or to each other (same real path or same device and inode, i.e. also
//    hard links), and their directories must exist and be writable (check_paths).
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace shakelab::tools {

// Above this, a numeric option value is refused outright: no option of shakelab
// has a meaningful value near it, and it keeps 309-digit numbers out of messages.
inline constexpr double kMaxOptionMagnitude = 1e15;

// Adds, in front of each numeric option's own checks, a check refusing non-finite
// and absurdly large values. Applies to all subcommands of `app`.
void add_numeric_guards(CLI::App& app);

// A CLI11 check for rates and other quantities that must be > 0 when given
// (e.g. --fps 0 is refused like --fps -1, although 0 is the "not given" default).
CLI::Validator positive_number();

enum class PathRole { kNone, kInput, kOutput };
// Role of option `flag` ("--plot", "MOVIE") of subcommand `command`.
PathRole path_role(const std::string& command, const CLI::Option& opt);

struct PathUse {
  std::string flag, path;
  PathRole role;
};
// The paths given to the parsed subcommand `cmd`.
std::vector<PathUse> collect_paths(const std::string& command, CLI::App& cmd);
// Throws shakelab::Error naming both flags when an output coincides with an input or
// another output, or an output directory is missing or not writable.
void check_paths(const std::string& command, const std::vector<PathUse>& uses);

}  // namespace shakelab::tools
