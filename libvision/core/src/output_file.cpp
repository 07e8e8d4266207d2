#include "shakelab/core/output_file.hpp"

#include <system_error>

#include "shakelab/core/error.hpp"

namespace fs = std::filesystem;

namespace shakelab::core {

fs::path partial_path(const fs::path& p) {
  fs::path out = p;
  out.replace_filename(p.stem().string() + ".partial" + p.extension().string());
  return out;
}

OutputFile::OutputFile(fs::path final_path) : final_(std::move(final_path)) {
  if (final_.empty()) throw Error("output path is empty");
  const fs::path parent = final_.has_parent_path() ? final_.parent_path() : fs::path(".");
  if (!fs::is_directory(parent))
    throw Error("output '" + final_.string() + "': directory '" + parent.string() +
                "' does not exist");
  if (fs::is_directory(final_))
    throw Error("output '" + final_.string() + "' is a directory, expected a file name");
  temp_ = partial_path(final_);
  std::error_code ec;
  fs::remove_all(temp_, ec);  // a stale partial from an earlier failed run
}

OutputFile::~OutputFile() {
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
    throw Error("cannot rename '" + temp_.string() + "' to '" + final_.string() +
                "': " + ec.message());
  committed_ = true;
}

}  // namespace shakelab::core
