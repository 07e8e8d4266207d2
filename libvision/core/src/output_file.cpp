#include "shakelab/core/output_file.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <system_error>

#include "shakelab/core/error.hpp"

namespace fs = std::filesystem;

namespace shakelab::core {
namespace {
bool g_overwrite_partial = false;
std::function<void(const std::string&)>& handler() {
  static std::function<void(const std::string&)> h;
  return h;
}
std::string errno_text(int e) { return std::strerror(e); }
fs::path parent_of(const fs::path& p) { return p.has_parent_path() ? p.parent_path() : fs::path("."); }
}  // namespace

void set_overwrite_partial(bool yes) { g_overwrite_partial = yes; }
bool overwrite_partial() { return g_overwrite_partial; }
void set_notice_handler(std::function<void(const std::string&)> h) { handler() = std::move(h); }
void notice(const std::string& message) {
  if (handler())
    handler()(message);
  else
    std::fprintf(stderr, "shakelab: %s\n", message.c_str());
}

fs::path partial_path(const fs::path& p) {
  fs::path out = p;
  out.replace_filename(p.stem().string() + ".partial" + p.extension().string());
  return out;
}

void require_writable_directory(const fs::path& dir, const std::string& what, const fs::path& path) {
  const std::string head = what + " '" + path.string() + "': directory '" + dir.string() + "'";
  struct stat st {};
  if (::stat(dir.c_str(), &st) != 0) throw Error(head + " is not usable: " + errno_text(errno));
  if (!S_ISDIR(st.st_mode)) throw Error(head + " is not a directory");
  if (::access(dir.c_str(), W_OK | X_OK) != 0) throw Error(head + " is not writable: " + errno_text(errno));
}

fs::path set_aside(const fs::path& path) {
  std::error_code ec;
  if (g_overwrite_partial) {
    fs::remove_all(path, ec);
    if (ec) throw Error("cannot remove the kept partial '" + path.string() + "': " + ec.message());
    notice("removed the partial '" + path.string() + "' of an earlier run (--overwrite-partial)");
    return {};
  }
  for (int n = 1; n < 100000; ++n) {
    fs::path aside = path;
    aside.replace_filename(path.stem().string() + "." + std::to_string(n) + path.extension().string());
    if (fs::exists(fs::symlink_status(aside))) continue;
    fs::rename(path, aside, ec);
    if (ec) throw Error("cannot move the earlier partial '" + path.string() + "' aside: " + ec.message());
    notice("kept the partial of an earlier run as '" + aside.string() +
           "' (pass --overwrite-partial to remove such files instead)");
    return aside;
  }
  throw Error("cannot move the earlier partial '" + path.string() + "' aside: too many kept partials");
}

OutputLock::OutputLock(const fs::path& target) {
  const fs::path dir = parent_of(target);
  lock_ = dir / ("." + target.filename().string() + ".lock");
  // Retry when the file we locked was unlinked by its previous holder meanwhile
  // (then another run may hold a lock on a new file of the same name).
  for (int attempt = 0; attempt < 100; ++attempt) {
    fd_ = ::open(lock_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) throw Error("output '" + target.string() + "': cannot create lock file '" + lock_.string() + "': " + errno_text(errno));
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const int e = errno;
      char buf[32] = {};
      [[maybe_unused]] auto n = ::pread(fd_, buf, sizeof buf - 1, 0);
      ::close(fd_);
      fd_ = -1;
      if (e == EWOULDBLOCK)
        throw Error("output '" + target.string() + "' is being written by another shakelab run (pid " +
                    std::string(buf[0] ? buf : "?") + ", lock '" + lock_.string() +
                    "'); wait for it to finish or choose another output name");
      throw Error("output '" + target.string() + "': cannot lock '" + lock_.string() + "': " + errno_text(e));
    }
    struct stat a {}, b {};
    if (::fstat(fd_, &a) == 0 && ::stat(lock_.c_str(), &b) == 0 && a.st_dev == b.st_dev && a.st_ino == b.st_ino) {
      const std::string pid = std::to_string(::getpid());
      [[maybe_unused]] auto t = ::ftruncate(fd_, 0);
      [[maybe_unused]] auto w = ::pwrite(fd_, pid.data(), pid.size(), 0);
      return;
    }
    ::close(fd_);
    fd_ = -1;
  }
  throw Error("output '" + target.string() + "': cannot lock '" + lock_.string() + "' (it keeps being replaced)");
}

void OutputLock::release() {
  if (fd_ < 0) return;
  ::unlink(lock_.c_str());  // while still holding the lock; see the inode check above
  ::close(fd_);
  fd_ = -1;
}

OutputLock::~OutputLock() { release(); }

namespace {
fs::path checked(fs::path p) {
  if (p.empty()) throw Error("output path is empty");
  require_writable_directory(parent_of(p), "output", p);
  if (fs::is_directory(p)) throw Error("output '" + p.string() + "' is a directory, expected a file name");
  return p;
}
}  // namespace

OutputFile::OutputFile(fs::path final_path) : final_(checked(std::move(final_path))), lock_(final_) {
  temp_ = partial_path(final_);
  // A partial from an earlier run: interrupted work, never deleted silently.
  if (fs::exists(fs::symlink_status(temp_))) set_aside(temp_);
}

OutputFile::~OutputFile() {
  // Our own failed run's partial (the lock proves it is ours).
  if (!committed_ && !keep_) {
    std::error_code ec;
    fs::remove_all(temp_, ec);
  }
}

void OutputFile::commit() {
  std::error_code ec;
  if (fs::is_directory(final_)) fs::remove_all(final_, ec);
  fs::rename(temp_, final_, ec);
  if (ec)
    throw Error("cannot rename '" + temp_.string() + "' to '" + final_.string() + "': " + ec.message());
  committed_ = true;
  lock_.release();
}

}  // namespace shakelab::core
