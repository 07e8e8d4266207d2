#pragma once
// Outputs are written under a temporary ".partial" name and renamed when complete,
// so a failed or interrupted run never leaves a file that looks finished.
//   results.h5      -> written as results.partial.h5
//   frames_%04d.png -> a PNG sequence is written into a temporary directory
#include <filesystem>
#include <string>

namespace shakelab::core {

class OutputFile {
 public:
  // Throws shakelab::Error if the parent directory does not exist or the final path
  // names a directory.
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
  bool committed_ = false, keep_ = false;
};

// The temporary name for `p`: <stem>.partial<ext>.
std::filesystem::path partial_path(const std::filesystem::path& p);

}  // namespace shakelab::core
