#pragma once
// Outputs are written under a temporary ".partial" name and renamed when complete,
// so a failed or interrupted run never leaves a file that looks finished.
//   results.h5      -> written as results.partial.h5
//   frames_%04d.png -> a PNG sequence is written into a temporary directory
//
// Concurrency and kept partials (issue 15): an OutputFile holds an exclusive flock
// on a lock file beside the output (".<name>.lock") from construction until commit
// or destruction, so a second run with the same output refuses (naming the pid of
// the first) instead of deleting the first run's partial. A partial left by an
// earlier run (interrupted or killed) is never deleted silently: it is renamed aside
// to <stem>.partial.N<ext> (and a notice says so), or removed when the user allowed
// it (set_overwrite_partial, the --overwrite-partial flag).
#include <filesystem>
#include <functional>
#include <string>

namespace shakelab::core {

// An exclusive advisory lock (flock) on `<dir>/.<name>.lock` for output `target`;
// throws shakelab::Error naming the output and the holder's pid when another
// process holds it. Released (and the lock file removed) on destruction.
class OutputLock {
 public:
  explicit OutputLock(const std::filesystem::path& target);
  ~OutputLock();
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;
  void release();
  const std::filesystem::path& lock_path() const { return lock_; }

 private:
  std::filesystem::path lock_;
  int fd_ = -1;
};

class OutputFile {
 public:
  // Throws shakelab::Error if the parent directory does not exist or is not
  // writable, the final path names a directory, or another run writes it.
  explicit OutputFile(std::filesystem::path final_path);
  ~OutputFile();
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  const std::filesystem::path& final_path() const { return final_; }
  // Where to write meanwhile: <stem>.partial<ext> next to the final file.
  const std::filesystem::path& temp_path() const { return temp_; }
  // Rename the temporary file to the final name (replacing an old one).
  void commit();
  // On interruption: keep the temporary file (clearly named .partial) instead of
  // deleting it, so the work done is not lost.
  void keep_partial() { keep_ = true; }
  bool committed() const { return committed_; }

 private:
  std::filesystem::path final_, temp_;
  OutputLock lock_;
  bool committed_ = false, keep_ = false;
};

// The temporary name for `p`: <stem>.partial<ext>.
std::filesystem::path partial_path(const std::filesystem::path& p);

// Checks that `dir` exists, is a directory and is writable by this process; throws
// Error("<what> '<path>': directory '<dir>' ...: <reason>") otherwise.
void require_writable_directory(const std::filesystem::path& dir, const std::string& what,
                                const std::filesystem::path& path);

// Moves an existing `path` (file or directory) aside to the first free
// <stem>.N<ext> (N = 1, 2, ...) and returns the new name, or removes it when
// overwrite_partial() is set (returns ""). Tells the notice handler either way.
std::filesystem::path set_aside(const std::filesystem::path& path);

// Process-wide: remove kept partials instead of renaming them aside (--overwrite-partial).
void set_overwrite_partial(bool yes);
bool overwrite_partial();
// Where the core's notices for the user go (default: stderr). Tools may redirect.
void set_notice_handler(std::function<void(const std::string&)> handler);
void notice(const std::string& message);

}  // namespace shakelab::core
