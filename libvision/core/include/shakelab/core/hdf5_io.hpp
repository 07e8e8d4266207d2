#pragma once
// Thin helpers over libhdf5's C API for shakelab's files.
//
// Conventions (docs/formats.md): every file carries provenance attributes on the
// root group (shakelab_version, command_line, created_utc, and source_file /
// source_fps when a movie was read); datasets are chunked and deflate-compressed;
// every dataset has a "units" attribute and, where useful, "axes".
//
// libhdf5 is loaded on first use (hdf5_api.hpp): the first H5Writer, H5Reader or
// other HDF5 helper of a process loads it, and a program that touches no HDF5 file
// never does. Failing to load it is a shakelab::Error naming the library.
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "shakelab/core/hdf5_handle.hpp"

namespace shakelab::core {

using AttrValue = std::variant<std::string, double, std::int64_t, std::vector<double>>;
struct Attr {
  std::string name;
  AttrValue value;
};
using Attrs = std::vector<Attr>;

struct Provenance {
  std::string command_line;
  std::string source_file;  // empty when there is none
  double source_fps = 0.0;  // recording rate used (0 = unknown)
};

// The version string compiled in (e.g. "0.1.0").
const char* shakelab_version();
// argv joined with shell-style quoting where needed.
std::string join_command_line(int argc, const char* const* argv);

// Loads libhdf5 if needed, silences its own error printing on the calling thread and
// records the OS reason of each failed call (errno text from the error stack) for
// hdf5_failure.
void hdf5_quiet();
// The message of a failed libhdf5 call with the OS reason of the failure ("No space
// left on device", "Read-only file system") when one is known, from the error stack
// or, failing that, from the file system holding `path`.
std::string hdf5_failure(const Hdf5Exception& e, const std::string& path);

// Whether a (possibly nested) link exists; unlike H5Lexists it does not fail
// when a parent group is missing.
bool hdf5_path_exists(hid_t file, const std::string& name);

// Writing. All functions throw shakelab::Error naming the file and dataset.
class H5Writer {
 public:
  explicit H5Writer(const std::string& path);  // creates (truncates) the file
  hid_t file() const { return file_.get(); }
  const std::string& path() const { return path_; }

  void write_provenance(const Provenance& p);
  void set_attrs(const std::string& object_path, const Attrs& attrs);
  // Creates the group `name` and any missing parent; an existing group is kept.
  void create_group(const std::string& name);

  // N-D dataset from contiguous row-major data; parents are created as needed.
  template <class T>
  void write(const std::string& name, const T* data, const std::vector<hsize_t>& dims,
             const Attrs& attrs = {});
  template <class T>
  void write(const std::string& name, const std::vector<T>& data, const Attrs& attrs = {}) {
    write(name, data.data(), {static_cast<hsize_t>(data.size())}, attrs);
  }
  void write_string(const std::string& name, const std::string& text, const Attrs& attrs = {});
  // Writes everything buffered to disk (H5Fflush): the file is readable from here on
  // even if the process is killed.
  void flush();
  // Crash safety (issue 15): flush() when hdf5_flush_interval_s() seconds have passed
  // since this file was last flushed here, so that after kill -9 a streaming output is
  // readable with what was written up to that flush. The owner of a record calls it
  // once the whole record is appended to every dataset it spans (one PIV pair, one
  // snapshot), so that a flush never falls between the datasets of one record.
  void flush_if_due();
  void close();

 private:
  std::string path_;
  H5Id file_;
  double last_flush_s_ = 0;  // steady-clock seconds of the last flush_if_due() flush
};

// A dataset that grows along its first axis, one record at a time (streaming).
//
// Crash safety (issues 15, 14): records are kept in memory until a whole chunk
// (records_per_chunk records) is ready and each compressed chunk is written exactly
// once. A compressed chunk that was rewritten as it filled changed size, so libhdf5
// moved it and could hand its old bytes to another dataset's chunk in the same flush
// while the file's index on disk still pointed there: kill -9 inside that flush left a
// chunk that does not inflate (CI, stop 23). Written once, no chunk is ever moved.
// The price: after kill -9 up to records_per_chunk - 1 records more than the last
// flush are lost, so datasets written record by record together (one PIV pair, one
// snapshot) take the same records_per_chunk to stay equally long. An appender never
// flushes; its owner calls H5Writer::flush_if_due() after each whole record.
// Unwritten records read as `fill` (NaN for floating-point types unless given): the
// one window libhdf5 leaves (a kill between writing a dataset's new extent and its
// chunk index, microseconds per chunk) then shows as NaN, not as plausible zeros.
template <class T>
class H5Appender {
 public:
  // record_dims: shape of one record (e.g. {width} for profiles, {h, w} for frames).
  H5Appender(H5Writer& w, const std::string& name, std::vector<hsize_t> record_dims,
             const Attrs& attrs = {}, int records_per_chunk = 16, std::optional<T> fill = std::nullopt);
  H5Appender(const H5Appender&) = delete;
  H5Appender& operator=(const H5Appender&) = delete;
  // Writes what is still held (a last, partial chunk) and closes the dataset; errors
  // are swallowed here, so owners call close() themselves before they commit a file.
  ~H5Appender();
  void append(const T* record);
  // Records appended so far (written or still held in memory).
  hsize_t size() const { return count_; }
  // Writes the records still held and closes the dataset; later appends are an error.
  // Call before the file is closed: a file closed while a dataset is open is only
  // finished when the dataset closes.
  void close();

 private:
  void write_held();
  H5Id ds_;
  std::vector<hsize_t> record_dims_;
  std::size_t record_size_ = 1;  // values per record
  hsize_t records_per_chunk_ = 1;
  hsize_t count_ = 0;            // records appended
  hsize_t written_ = 0;          // records handed to libhdf5
  std::vector<T> held_;          // records count_ - written_, not yet written
  std::string where_;
  std::string file_path_;
};

// The interval of H5Writer::flush_if_due(): 2 s by default; the environment variable
// SHAKELAB_FLUSH_S overrides it (0: at every call, for tests).
double hdf5_flush_interval_s();

// Reading.
class H5Reader {
 public:
  // Opens `path` read-only after the damaged-file probe (hdf5_probe.hpp); `probe` =
  // false skips it, only for a caller that has just probed this path itself.
  explicit H5Reader(const std::string& path, bool probe = true);
  bool exists(const std::string& name) const;
  // Shape of a dataset.
  std::vector<hsize_t> dims(const std::string& name) const;
  template <class T>
  std::vector<T> read(const std::string& name, std::vector<hsize_t>* dims_out = nullptr) const;
  std::string read_string(const std::string& name) const;
  bool has_attr(const std::string& object, const std::string& attr) const;
  double attr_double(const std::string& object, const std::string& attr) const;
  std::int64_t attr_int(const std::string& object, const std::string& attr) const;
  std::string attr_string(const std::string& object, const std::string& attr) const;
  std::vector<double> attr_doubles(const std::string& object, const std::string& attr) const;
  hid_t file() const { return file_.get(); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  H5Id file_;
};

}  // namespace shakelab::core
