#include "shakelab/core/fs_error.hpp"

#include <sys/statvfs.h>

#include <cerrno>
#include <cstring>

namespace fs = std::filesystem;

namespace shakelab::core {

std::string errno_text(int err) { return std::strerror(err); }

std::string file_system_reason(const fs::path& path) {
  // Walk up to an existing ancestor: the file itself may not exist yet.
  fs::path p = path.empty() ? fs::path(".") : path;
  struct statvfs st {};
  for (int i = 0; i < 64; ++i) {
    if (::statvfs(p.c_str(), &st) == 0) {
      if (st.f_flag & ST_RDONLY) return errno_text(EROFS);
      // Less than one block (or no inode) left to an unprivileged writer: full.
      if (st.f_bavail == 0 || (st.f_files > 0 && st.f_favail == 0)) return errno_text(ENOSPC);
      return "";
    }
    if (!p.has_parent_path() || p.parent_path() == p) break;
    p = p.parent_path();
  }
  return "";
}

std::string space_note(const fs::path& path) {
  const std::string r = file_system_reason(path);
  return r.empty() ? std::string() : ": " + r;
}

}  // namespace shakelab::core
