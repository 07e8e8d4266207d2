#pragma once
// Operating-system reasons for failed writes, for error messages (issue 15): the
// user must read "No space left on device" or "Read-only file system", not
// "H5Fcreate failed".
#include <filesystem>
#include <string>

namespace shakelab::core {

// strerror(errno) for `err`.
std::string errno_text(int err);

// The reason a write under `path` (a file or directory) most likely failed:
// "Read-only file system" when its file system is mounted read-only, "No space
// left on device" when it has no free blocks (or inodes) for this process, else "".
std::string file_system_reason(const std::filesystem::path& path);

// ": <reason>" (or "" when nothing is wrong with the file system): appended to
// messages about writes whose library (OpenCV, HDF5) hides errno.
std::string space_note(const std::filesystem::path& path);

}  // namespace shakelab::core
