#include "guard.hpp"

#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <stdexcept>

#include "common.hpp"
#include "shakelab/core/output_file.hpp"
#include "shakelab/core/pattern.hpp"
#include "shakelab/vision/error.hpp"

namespace fs = std::filesystem;

namespace shakelab::tools {
namespace {

bool is_numeric_type(const std::string& t) {
  return t.find("FLOAT") != std::string::npos || t.find("INT") != std::string::npos ||
         t.find("NUMBER") != std::string::npos;
}

// A copy of user text short enough for a message.
std::string shown(const std::string& s) { return s.size() <= 40 ? s : s.substr(0, 37) + "..."; }

std::string numeric_check(std::string& text) {
  const char* b = text.c_str();
  char* end = nullptr;
  const double v = std::strtod(b, &end);
  if (end == b) return "";  // not a number: CLI11's conversion reports it
  while (*end == ' ') ++end;
  if (*end != '\0') return "";
  if (!std::isfinite(v)) return "'" + shown(text) + "' is not a finite number";
  if (std::fabs(v) > kMaxOptionMagnitude)
    return "'" + shown(text) + "' is out of range: no shakelab option takes a magnitude above 1e15";
  return "";
}

}  // namespace

void add_numeric_guards(CLI::App& app) {
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
    for (CLI::Option* opt : sub->get_options([](const CLI::Option*) { return true; })) {
      if (opt->get_expected_min() == 0 || !is_numeric_type(opt->get_type_name())) continue;
      opt->transform(CLI::Validator(numeric_check, "", "finite"));
    }
    add_numeric_guards(*sub);  // option groups are subcommands without a name
  }
}

CLI::Validator positive_number() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (end == text.c_str()) return "";  // CLI11's conversion reports non-numbers
        if (!(v > 0)) return "'" + shown(text) + "': expected a value > 0";
        return "";
      },
      "> 0", "positive");
}

PathRole path_role(const std::string& command, const CLI::Option& opt) {
  if (opt.get_expected_min() == 0) return PathRole::kNone;  // a flag
  const std::string t = opt.get_type_name();
  if (is_numeric_type(t)) return PathRole::kNone;
  const std::string name = opt.get_name(false, true);
  // Positional arguments are the command's inputs (MOVIE, scene, FIELD, ...).
  if (opt.nonpositional() == false) return PathRole::kInput;
  static const std::set<std::string> outputs{"-o", "--output", "--plot", "--csv", "--spacetime", "--checkpoint",
                                             "--thin-copy", "--piv-png", "--profiles", "--h5"};
  static const std::set<std::string> inputs{"--resume", "--piv", "--mask"};
  for (const auto& n : opt.get_lnames())
    if (outputs.count("--" + n)) return PathRole::kOutput;
  for (const auto& n : opt.get_snames())
    if (outputs.count("-" + n)) return PathRole::kOutput;
  for (const auto& n : opt.get_lnames())
    if (inputs.count("--" + n)) return PathRole::kInput;
  // profile --overlay names profile files to draw together (in compare it is a list of overlay kinds).
  // phase-diagram --overlay is a CSV of boundaries to draw.
  if ((command == "profile" || command == "phase-diagram") && name.find("overlay") != std::string::npos)
    return PathRole::kInput;
  return PathRole::kNone;
}

const std::vector<SideOutput>& side_outputs() {
  static const std::vector<SideOutput> table{
      {"profile", "--csv", "_mean.csv", "--csv", "--no-pictures"},
      {"profile", "--plot", "_mean.png", "--plot", "--no-pictures"},
      {"profile", "--spacetime", "_spacetime.png", "--spacetime", "--no-pictures"},
      // piv: the field of a single pair as CSV and PNG, or the mean of many as PNG
      // (which one is known only after the run: both are checked).
      {"piv", "single-csv", ".csv", "--csv", "--no-pictures"},
      {"piv", "single-picture", ".png", "", "--no-pictures"},
      {"piv", "mean-picture", "_mean.png", "", "--no-pictures"},
      // piv --plot: one picture per pair, OUTPUT_pair%06d.png (the pair's first frame).
      {"piv", "--plot", "_pair%06d.png", "", "--no-pictures", false, "--plot"},
      {"symmetry", "--plot", ".png", "--plot", "--no-pictures"},
      {"patterns", "--plot", ".png", "--plot", "--no-pictures"},
      {"render", "camera", "_camera.txt", "", "--no-sidecar"},
      {"compare", "--piv-png", "_piv.png", "--piv-png", "--no-pictures"},
      {"compare", "--profiles", "_profiles.png", "--profiles", "--no-pictures"},
      {"simulate", "--checkpoint", ".ckpt.h5", "--checkpoint", ""},
      {"phase-diagram", "--h5", ".h5", "--h5", ""},
      {"phase-diagram", "--csv", ".csv", "--csv", ""},
      // piv-synth: -o NAME is a prefix (NAME_a.png, NAME_b.png; NAME_%04d.png for a movie).
      {"piv-synth", "frame-a", "_a.png", "", "", true},
      {"piv-synth", "frame-b", "_b.png", "", "", true},
      {"piv-synth", "truth", "_truth.h5", "", "", true},
  };
  return table;
}

std::string side_output_path(const std::string& command, const std::string& key, const std::string& output) {
  for (const auto& s : side_outputs())
    if (command == s.command && key == s.key) return s.prefix ? output + s.suffix : sibling(output, s.suffix);
  throw std::logic_error("side output '" + key + "' of '" + command + "' is not in side_outputs()");
}

std::vector<PathUse> collect_paths(const std::string& command, CLI::App& cmd) {
  std::vector<PathUse> uses;
  const auto add_from = [&](CLI::App& a, auto& self) -> void {
    for (const CLI::Option* opt : a.get_options([](const CLI::Option*) { return true; })) {
      const PathRole role = path_role(command, *opt);
      if (role == PathRole::kNone || opt->count() == 0) continue;
      for (const std::string& v : opt->results()) {
        if (v.empty() || (role == PathRole::kInput && v == "auto")) continue;
        uses.push_back({opt->get_name(), v, role});
      }
    }
    for (CLI::App* g : a.get_subcommands([](CLI::App* s) { return s->get_name().empty(); })) self(*g, self);
  };
  add_from(cmd, add_from);
  // The default side outputs: derived from -o unless named or turned off.
  const auto given = [&cmd](const char* flag) {
    if (*flag == '\0') return false;
    const CLI::Option* opt = cmd.get_option_no_throw(flag);
    return opt != nullptr && opt->count() > 0;
  };
  std::string output;
  for (const auto& u : uses)
    if (u.role == PathRole::kOutput && (u.flag == "-o" || u.flag == "--output")) output = u.path;
  if (!output.empty())
    for (const auto& s : side_outputs()) {
      if (command != s.command || given(s.named_by) || given(s.disabled_by)) continue;
      if (*s.enabled_by != '\0' && !given(s.enabled_by)) continue;
      const std::string flag = *s.named_by != '\0' ? std::string(s.named_by) + " (default from -o)"
                                                   : "the default " + std::string(s.key) + " output";
      uses.push_back({flag, side_output_path(command, s.key, output), PathRole::kOutput, true});
    }
  return uses;
}

namespace {
// What a path refers to: device and inode when it exists (hard links and symlinks
// compare equal), and its absolute lexical form for names not yet created.
struct Identity {
  bool exists = false;
  dev_t dev = 0;
  ino_t ino = 0;
  mode_t mode = 0;
  std::string name;
};

Identity identify(const std::string& path) {
  Identity id;
  std::string file = path;
  // "file.h5:/dataset" inputs name the file before ':/'.
  if (const auto p = file.rfind(":/"); p != std::string::npos && p > 0 && !fs::exists(file)) file = file.substr(0, p);
  struct stat st {};
  if (::stat(file.c_str(), &st) == 0) {
    id.exists = true;
    id.dev = st.st_dev;
    id.ino = st.st_ino;
    id.mode = st.st_mode;
  }
  std::error_code ec;
  fs::path abs = fs::weakly_canonical(fs::absolute(file, ec), ec);
  id.name = (ec ? fs::path(file) : abs).lexically_normal().string();
  while (id.name.size() > 1 && id.name.back() == '/') id.name.pop_back();
  return id;
}

bool same(const Identity& a, const Identity& b) {
  if (a.exists && b.exists) return a.dev == b.dev && a.ino == b.ino;
  return a.name == b.name;
}

// Whether `name` is one of the files of the numbered output `pattern` (absolute
// names; "dir/v_pair%06d.png" holds "dir/v_pair000012.png"): a numbered output
// must not overwrite an input that happens to be one of its numbers.
bool in_pattern(const std::string& pattern, const std::string& name) {
  if (!core::looks_like_pattern(pattern)) return false;
  const auto p = pattern.find('%');
  auto q = p + 1;
  while (q < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[q]))) ++q;
  if (q >= pattern.size() || (pattern[q] != 'd' && pattern[q] != 'i')) return false;
  const std::string prefix = pattern.substr(0, p), suffix = pattern.substr(q + 1);
  if (name.size() <= prefix.size() + suffix.size() || !name.starts_with(prefix) || !name.ends_with(suffix))
    return false;
  const std::string digits = name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
  return std::all_of(digits.begin(), digits.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
}

// Commands whose -o names a directory they create or continue (a sweep's tasks).
bool output_is_directory(const std::string& command, const PathUse& u) {
  return command == "sweep" && (u.flag == "-o" || u.flag == "--output");
}

void check_output_directory(const PathUse& u, bool is_directory) {
  fs::path p(u.path);
  // A PNG pattern "dir/f_%05d.png" or a directory "dir/" is created by the sink:
  // the nearest existing ancestor must be writable.
  // A derived side output lies beside -o, in a directory a PNG-sequence -o may create.
  const bool creates_dir =
      is_directory || u.derived || u.path.back() == '/' || u.path.find('%') != std::string::npos;
  fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  if (u.path.back() == '/') dir = p.parent_path();
  if (dir.empty()) dir = ".";
  if (creates_dir)
    while (!fs::exists(dir)) {
      if (!dir.has_parent_path() || dir.parent_path() == dir) {
        dir = ".";
        break;
      }
      dir = dir.parent_path();
    }
  core::require_writable_directory(dir, u.flag, p);
  std::error_code ec;
  if ((!creates_dir || u.derived) && fs::is_directory(p, ec))
    throw Error(u.flag + " '" + u.path + "' is a directory, expected a file name");
}
}  // namespace

void check_paths(const std::string& command, const std::vector<PathUse>& uses) {
  struct Entry {
    const PathUse* use;
    Identity id;
    bool partial;
  };
  std::vector<Entry> inputs, outputs;
  for (const auto& u : uses) {
    if (u.role == PathRole::kInput) {
      inputs.push_back({&u, identify(u.path), false});
      // Every reader opens its input more than once (the format is told by its first
      // bytes, then the file is read; HDF5 is checked in a child process first) and
      // seeks in it: a pipe would make the first open wait for a writer and the rest
      // read nothing. `<(...)` and /dev/stdin name pipes.
      const mode_t m = inputs.back().id.mode;
      if (inputs.back().id.exists && (S_ISFIFO(m) || S_ISSOCK(m)))
        throw Error(u.flag + " '" + u.path + "' is " + (S_ISFIFO(m) ? "a pipe (FIFO)" : "a socket") +
                    ", not a regular file: shakelab reads an input more than once and seeks in it; save it to a "
                    "file first");
    }
    if (u.role == PathRole::kOutput) {
      check_output_directory(u, output_is_directory(command, u));
      outputs.push_back({&u, identify(u.path), false});
      // Its .partial name is written too (and renamed over the final name).
      outputs.push_back({&u, identify(core::partial_path(u.path).string()), true});
    }
  }
  const auto describe = [](const Entry& e) {
    return e.use->flag + " '" + e.use->path + "'" + (e.partial ? " (its temporary .partial file)" : "");
  };
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    for (const auto& in : inputs) {
      // simulate rewrites the checkpoint it resumed from, by design (it is read
      // completely first): --checkpoint X --resume X continues a run in place.
      if (command == "simulate" && outputs[i].use->flag.starts_with("--checkpoint") && in.use->flag == "--resume" &&
          !outputs[i].partial)
        continue;
      if (same(outputs[i].id, in.id) || in_pattern(outputs[i].id.name, in.id.name))
        throw Error("output " + describe(outputs[i]) + " is the input " + describe(in) +
                    ": refusing to overwrite an input; choose another output name");
    }
    for (std::size_t j = i + 1; j < outputs.size(); ++j)
      if (outputs[i].use != outputs[j].use && same(outputs[i].id, outputs[j].id))
        throw Error("outputs " + describe(outputs[i]) + " and " + describe(outputs[j]) +
                    " are the same file; give them different names");
  }
}

namespace {
std::string gib(double bytes) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.3g GiB", bytes / (1024.0 * 1024.0 * 1024.0));
  return buf;
}
}  // namespace

void require_memory(const std::string& what, double bytes) {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page <= 0) return;  // unknown: nothing to compare with
  const double phys = static_cast<double>(pages) * static_cast<double>(page);
  if (bytes > phys)
    throw Error(what + ": needs about " + gib(bytes) + " of memory at once, more than this machine's " + gib(phys) +
                "; choose smaller sizes or fewer frames");
}

void require_disk(const std::string& what, const std::string& output, double bytes, double compression) {
  fs::path dir = fs::path(output).has_parent_path() ? fs::path(output).parent_path() : fs::path(".");
  while (!dir.empty() && !fs::exists(dir) && dir.has_parent_path() && dir.parent_path() != dir) dir = dir.parent_path();
  struct statvfs st {};
  if (::statvfs(dir.empty() ? "." : dir.c_str(), &st) != 0) return;  // the writer reports its own errors
  const double free_bytes = static_cast<double>(st.f_bavail) * static_cast<double>(st.f_frsize);
  if (bytes > free_bytes)
    throw Error(what + ": the output '" + output + "' needs at least " + gib(bytes) + " (raw size / " +
                std::to_string(static_cast<int>(compression)) + ", the best compression assumed) but '" +
                dir.string() + "' has " + gib(free_bytes) + " free");
}

double movie_bytes_lower_bound(double width, double height, double frames, double bytes_per_px,
                               double compression) {
  return width * height * frames * bytes_per_px / compression;
}

}  // namespace shakelab::tools
