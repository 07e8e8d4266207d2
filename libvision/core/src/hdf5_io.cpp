#include "shakelab/core/hdf5_io.hpp"

#include <algorithm>
#include <chrono>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <limits>
#include <type_traits>
#include <vector>

#include <unistd.h>

#include "shakelab/core/error.hpp"
#include "shakelab/core/fs_error.hpp"
#include "shakelab/core/hdf5_api.hpp"
#include "shakelab/core/hdf5_chunks.hpp"
#include "shakelab/core/hdf5_probe.hpp"

#ifndef SHAKELAB_VERSION
#define SHAKELAB_VERSION "unknown"
#endif

namespace shakelab::core {
namespace {

template <class T>
hid_t h5_type(const Hdf5Api& h);
template <>
hid_t h5_type<float>(const Hdf5Api& h) { return h.H5T_NATIVE_FLOAT_g; }
template <>
hid_t h5_type<double>(const Hdf5Api& h) { return h.H5T_NATIVE_DOUBLE_g; }
template <>
hid_t h5_type<std::uint8_t>(const Hdf5Api& h) { return h.H5T_NATIVE_UINT8_g; }
template <>
hid_t h5_type<std::uint16_t>(const Hdf5Api& h) { return h.H5T_NATIVE_UINT16_g; }
template <>
hid_t h5_type<std::int8_t>(const Hdf5Api& h) { return h.H5T_NATIVE_INT8_g; }
template <>
hid_t h5_type<std::int32_t>(const Hdf5Api& h) { return h.H5T_NATIVE_INT32_g; }
template <>
hid_t h5_type<std::int64_t>(const Hdf5Api& h) { return h.H5T_NATIVE_INT64_g; }
template <>
hid_t h5_type<std::uint32_t>(const Hdf5Api& h) { return h.H5T_NATIVE_UINT32_g; }
template <>
hid_t h5_type<std::uint64_t>(const Hdf5Api& h) { return h.H5T_NATIVE_UINT64_g; }

// The OS reason of the latest failed HDF5 call, taken from HDF5's error stack while
// it is still intact (the automatic error handler runs inside the failing call; by
// the time the exception is caught, the closes of the handles unwound have cleared
// the stack). The sec2 driver records it as "errno = 28, error message = '...'".
thread_local std::string t_os_reason;

herr_t walk_error(unsigned, const H5E_error2_t* e, void*) {
  if (e != nullptr && e->desc != nullptr) {
    const std::string d = e->desc;
    const std::string key = "error message = '";
    if (const auto p = d.find(key); p != std::string::npos) {
      const auto q = d.find('\'', p + key.size());
      t_os_reason = d.substr(p + key.size(), q == std::string::npos ? std::string::npos : q - p - key.size());
    }
  }
  return 0;
}

// After a failed write (disk full, read-only, I/O error) HDF5 1.10 may crash in
// H5Fclose of that file (seen: segfault in H5F__close when simulate's recorder was
// destroyed on a full disk). The run is failing anyway, so every file open for
// writing is abandoned: an extra reference keeps the handles' closes from really
// closing it, and main() leaves with _Exit, skipping HDF5's atexit close.
// What was flushed before stays readable; the .partial name says it is incomplete.
void abandon_writable_files(const Hdf5Api& h) {
  static std::vector<hid_t> abandoned;
  const ssize_t n = h.H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_FILE);
  if (n <= 0) return;
  std::vector<hid_t> ids(static_cast<std::size_t>(n));
  const ssize_t got = h.H5Fget_obj_ids(H5F_OBJ_ALL, H5F_OBJ_FILE, static_cast<std::size_t>(n), ids.data());
  for (ssize_t i = 0; i < got; ++i) {
    const hid_t id = ids[static_cast<std::size_t>(i)];
    unsigned intent = 0;
    if (h.H5Fget_intent(id, &intent) < 0 || !(intent & H5F_ACC_RDWR)) continue;
    if (std::find(abandoned.begin(), abandoned.end(), id) != abandoned.end()) continue;
    h.H5Iinc_ref(id);
    abandoned.push_back(id);
  }
}

bool is_write_failure(const std::string& reason) {
  for (int e : {ENOSPC, EDQUOT, EROFS, EIO, EFBIG})
    if (reason == std::strerror(e)) return true;
  return false;
}

herr_t capture_error(hid_t stack, void*) {
  const Hdf5Api& h = hdf5_api();
  t_os_reason.clear();
  h.H5Ewalk2(stack, H5E_WALK_DOWNWARD, walk_error, nullptr);
  if (is_write_failure(t_os_reason)) {
    const std::string keep = t_os_reason;  // the calls below run through this handler only on failure
    abandon_writable_files(h);
    t_os_reason = keep;
  }
  return 0;  // print nothing: the message reaches the user through shakelab::Error
}

}  // namespace

void hdf5_quiet() { hdf5_api().H5Eset_auto2(H5E_DEFAULT, capture_error, nullptr); }

std::string hdf5_failure(const Hdf5Exception& e, const std::string& path) {
  std::string why = e.what();
  std::string os = std::move(t_os_reason);
  t_os_reason.clear();
  if (os.empty() && !path.empty()) os = file_system_reason(path);
  if (!os.empty()) why += ": " + os;
  return why;
}

bool hdf5_path_exists(hid_t f, const std::string& name) {
  const Hdf5Api& h = hdf5_api();
  std::size_t pos = 1;
  while (pos != std::string::npos) {
    pos = name.find('/', pos);
    // (negative: a failure, e.g. a prefix that is not a group: no such path)
    if (h.H5Lexists(f, name.substr(0, pos).c_str(), H5P_DEFAULT) <= 0) return false;
    if (pos != std::string::npos) ++pos;
  }
  return true;
}

namespace {
H5Id make_parents(const Hdf5Api& h) {
  H5Id l(h5_check(h.H5Pcreate(h.H5P_CLS_LINK_CREATE_ID_g), "H5Pcreate"));
  h5_check(h.H5Pset_create_intermediate_group(l.get(), 1), "H5Pset_create_intermediate_group");
  return l;
}

// A new attribute `name` of `obj` of type `type` and shape `space`, holding `data`.
void create_attr(const Hdf5Api& h, hid_t obj, const std::string& name, hid_t type, hid_t space, const void* data,
                 bool write) {
  H5Id at(h5_check(h.H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), "H5Acreate2"));
  if (write) h5_check(h.H5Awrite(at.get(), type, data), "H5Awrite");
}

void write_attr(const Hdf5Api& h, hid_t obj, const Attr& a) {
  if (h5_check(h.H5Aexists(obj, a.name.c_str()), "H5Aexists") > 0) h5_check(h.H5Adelete(obj, a.name.c_str()), "H5Adelete");
  std::visit(
      [&](const auto& v) {
        using V = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<V, std::string>) {
          // Fixed-length, NUL-terminated C string of the text's length (one byte for "").
          H5Id st(h5_check(h.H5Tcopy(h.H5T_C_S1_g), "H5Tcopy"));
          h5_check(h.H5Tset_size(st.get(), std::max<std::size_t>(v.size(), 1)), "H5Tset_size");
          H5Id sp(h5_check(h.H5Screate(H5S_SCALAR), "H5Screate"));
          create_attr(h, obj, a.name, st.get(), sp.get(), v.c_str(), true);
        } else if constexpr (std::is_same_v<V, double> || std::is_same_v<V, std::int64_t>) {
          H5Id sp(h5_check(h.H5Screate(H5S_SCALAR), "H5Screate"));
          create_attr(h, obj, a.name, h5_type<V>(h), sp.get(), &v, true);
        } else {
          const hsize_t n = v.size();
          H5Id sp(h5_check(h.H5Screate_simple(1, &n, nullptr), "H5Screate_simple"));
          create_attr(h, obj, a.name, h.H5T_NATIVE_DOUBLE_g, sp.get(), v.data(), n > 0);
        }
      },
      a.value);
}

// Chunk shape: whole trailing dimensions, and enough leading records for ~64 KiB+.
std::vector<hsize_t> chunk_for(const std::vector<hsize_t>& dims, std::size_t elem) {
  std::vector<hsize_t> c = dims;
  for (auto& d : c) d = std::max<hsize_t>(d, 1);
  hsize_t rest = elem;
  for (std::size_t i = 1; i < c.size(); ++i) rest *= c[i];
  const hsize_t want = std::max<hsize_t>(1, (1u << 18) / std::max<hsize_t>(rest, 1));
  c[0] = std::min(c[0], want);
  return c;
}

// Dataset creation properties: chunks of `chunk`, shuffle, deflate level 4.
H5Id compressed_plist(const Hdf5Api& h, const std::vector<hsize_t>& chunk) {
  H5Id plist(h5_check(h.H5Pcreate(h.H5P_CLS_DATASET_CREATE_ID_g), "H5Pcreate"));
  h5_check(h.H5Pset_chunk(plist.get(), static_cast<int>(chunk.size()), chunk.data()), "H5Pset_chunk");
  h5_check(h.H5Pset_shuffle(plist.get()), "H5Pset_shuffle");
  h5_check(h.H5Pset_deflate(plist.get(), 4), "H5Pset_deflate");
  return plist;
}

std::string utc_now() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

}  // namespace

const char* shakelab_version() { return SHAKELAB_VERSION; }

std::string join_command_line(int argc, const char* const* argv) {
  std::string out;
  for (int i = 0; i < argc; ++i) {
    std::string a = argv[i];
    const bool quote = a.empty() || a.find_first_of(" \t'\"$`\\*?;&|<>()") != std::string::npos;
    if (i) out += ' ';
    if (quote) {
      std::string q = "'";
      for (char c : a) q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
      out += q + "'";
    } else {
      out += a;
    }
  }
  return out;
}

H5Writer::H5Writer(const std::string& path) : path_(path) {
  hdf5_quiet();
  try {
    file_ = H5Id(h5_check(hdf5_api().H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), "H5Fcreate"));
  } catch (const Hdf5Exception& e) {
    throw Error("cannot create HDF5 file '" + path + "': " + hdf5_failure(e, path));
  }
}

void H5Writer::write_provenance(const Provenance& p) {
  Attrs a{{"shakelab_version", std::string(shakelab_version())},
          {"command_line", p.command_line},
          {"created_utc", utc_now()}};
  if (!p.source_file.empty()) a.push_back({"source_file", p.source_file});
  if (p.source_fps > 0) a.push_back({"source_fps", p.source_fps});
  set_attrs("/", a);
}

void H5Writer::set_attrs(const std::string& object_path, const Attrs& attrs) {
  const Hdf5Api& h = hdf5_api();
  try {
    // A group or a dataset alike.
    H5Id obj(h5_check(h.H5Oopen(file_.get(), object_path.c_str(), H5P_DEFAULT), "H5Oopen"));
    for (const auto& a : attrs) write_attr(h, obj.get(), a);
  } catch (const Hdf5Exception& e) {
    throw Error("cannot write attributes of '" + object_path + "' in '" + path_ +
                "': " + hdf5_failure(e, path_));
  }
}

void H5Writer::create_group(const std::string& name) {
  const Hdf5Api& h = hdf5_api();
  try {
    if (hdf5_path_exists(file_.get(), name)) return;
    const H5Id lcpl = make_parents(h);
    H5Id g(h5_check(h.H5Gcreate2(file_.get(), name.c_str(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT), "H5Gcreate2"));
  } catch (const Hdf5Exception& e) {
    throw Error("cannot create group " + name + " in '" + path_ + "': " + hdf5_failure(e, path_));
  }
}

template <class T>
void H5Writer::write(const std::string& name, const T* data, const std::vector<hsize_t>& dims,
                     const Attrs& attrs) {
  const Hdf5Api& h = hdf5_api();
  try {
    H5Id space(h5_check(h.H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), "H5Screate_simple"));
    hsize_t total = 1;
    for (auto d : dims) total *= d;
    H5Id plist = total > 0 ? compressed_plist(h, chunk_for(dims, sizeof(T)))
                           : H5Id(h5_check(h.H5Pcreate(h.H5P_CLS_DATASET_CREATE_ID_g), "H5Pcreate"));
    if (hdf5_path_exists(file_.get(), name)) h5_check(h.H5Ldelete(file_.get(), name.c_str(), H5P_DEFAULT), "H5Ldelete");
    const H5Id lcpl = make_parents(h);
    H5Id ds(h5_check(h.H5Dcreate2(file_.get(), name.c_str(), h5_type<T>(h), space.get(), lcpl.get(), plist.get(),
                                  H5P_DEFAULT),
                     "H5Dcreate2"));
    if (total > 0) h5_check(h.H5Dwrite(ds.get(), h5_type<T>(h), H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "H5Dwrite");
    for (const auto& a : attrs) write_attr(h, ds.get(), a);
  } catch (const Hdf5Exception& e) {
    throw Error("cannot write dataset '" + name + "' to '" + path_ + "': " + hdf5_failure(e, path_));
  }
}

void H5Writer::write_string(const std::string& name, const std::string& text, const Attrs& attrs) {
  const Hdf5Api& h = hdf5_api();
  try {
    H5Id st(h5_check(h.H5Tcopy(h.H5T_C_S1_g), "H5Tcopy"));
    h5_check(h.H5Tset_size(st.get(), std::max<std::size_t>(text.size(), 1)), "H5Tset_size");
    H5Id space(h5_check(h.H5Screate(H5S_SCALAR), "H5Screate"));
    if (hdf5_path_exists(file_.get(), name)) h5_check(h.H5Ldelete(file_.get(), name.c_str(), H5P_DEFAULT), "H5Ldelete");
    const H5Id lcpl = make_parents(h);
    H5Id ds(h5_check(h.H5Dcreate2(file_.get(), name.c_str(), st.get(), space.get(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT),
                     "H5Dcreate2"));
    h5_check(h.H5Dwrite(ds.get(), st.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, text.c_str()), "H5Dwrite");
    for (const auto& a : attrs) write_attr(h, ds.get(), a);
  } catch (const Hdf5Exception& e) {
    throw Error("cannot write '" + name + "' to '" + path_ + "': " + hdf5_failure(e, path_));
  }
}

void H5Writer::flush() {
  try {
    h5_check(hdf5_api().H5Fflush(file_.get(), H5F_SCOPE_GLOBAL), "H5Fflush");
  } catch (const Hdf5Exception& e) {
    throw Error("cannot flush HDF5 file '" + path_ + "': " + hdf5_failure(e, path_));
  }
}

double hdf5_flush_interval_s() {
  static const double s = [] {
    if (const char* e = std::getenv("SHAKELAB_FLUSH_S")) {
      char* end = nullptr;
      const double v = std::strtod(e, &end);
      if (end != e && v >= 0 && v < 1e6) return v;
    }
    return 2.0;
  }();
  return s;
}

namespace {
double steady_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

void H5Writer::flush_if_due() {
  const double now = steady_s();
  if (last_flush_s_ == 0) last_flush_s_ = now;  // the first call starts the clock
  if (now - last_flush_s_ < hdf5_flush_interval_s()) return;
  flush();
  last_flush_s_ = now;
}

void H5Writer::close() {
  try {
    h5_check(file_.close(), "H5Fclose");
  } catch (const Hdf5Exception& e) {
    throw Error("cannot close HDF5 file '" + path_ + "': " + hdf5_failure(e, path_));
  }
}

#define SHAKELAB_INSTANTIATE(T)                                                     \
  template void H5Writer::write<T>(const std::string&, const T*, const std::vector<hsize_t>&, \
                                   const Attrs&);
SHAKELAB_INSTANTIATE(float)
SHAKELAB_INSTANTIATE(double)
SHAKELAB_INSTANTIATE(std::uint8_t)
SHAKELAB_INSTANTIATE(std::uint16_t)
SHAKELAB_INSTANTIATE(std::int8_t)
SHAKELAB_INSTANTIATE(std::int32_t)
SHAKELAB_INSTANTIATE(std::int64_t)
SHAKELAB_INSTANTIATE(std::uint32_t)
SHAKELAB_INSTANTIATE(std::uint64_t)
#undef SHAKELAB_INSTANTIATE

// ------------------------------------------------------------------ appender
template <class T>
H5Appender<T>::H5Appender(H5Writer& w, const std::string& name, std::vector<hsize_t> record_dims,
                          const Attrs& attrs, int records_per_chunk, std::optional<T> fill)
    : record_dims_(std::move(record_dims)),
      records_per_chunk_(static_cast<hsize_t>(std::max(records_per_chunk, 1))),
      where_("'" + name + "' in '" + w.path() + "'"),
      file_path_(w.path()) {
  const Hdf5Api& h = hdf5_api();
  for (auto d : record_dims_) record_size_ *= static_cast<std::size_t>(d);
  if constexpr (std::is_floating_point_v<T>)
    if (!fill) fill = std::numeric_limits<T>::quiet_NaN();
  try {
    std::vector<hsize_t> dims{0}, maxdims{H5S_UNLIMITED}, chunk{records_per_chunk_};
    for (auto d : record_dims_) {
      dims.push_back(d);
      maxdims.push_back(d);
      chunk.push_back(std::max<hsize_t>(d, 1));
    }
    H5Id space(h5_check(h.H5Screate_simple(static_cast<int>(dims.size()), dims.data(), maxdims.data()),
                        "H5Screate_simple"));
    const H5Id plist = compressed_plist(h, chunk);
    if (fill) h5_check(h.H5Pset_fill_value(plist.get(), h5_type<T>(h), &*fill), "H5Pset_fill_value");
    const H5Id lcpl = make_parents(h);
    ds_ = H5Id(h5_check(
        h.H5Dcreate2(w.file(), name.c_str(), h5_type<T>(h), space.get(), lcpl.get(), plist.get(), H5P_DEFAULT),
        "H5Dcreate2"));
    for (const auto& a : attrs) write_attr(h, ds_.get(), a);
  } catch (const Hdf5Exception& e) {
    throw Error("cannot create dataset " + where_ + ": " + hdf5_failure(e, w.path()));
  }
  held_.reserve(static_cast<std::size_t>(records_per_chunk_) * record_size_);
}

template <class T>
H5Appender<T>::~H5Appender() {
  try {
    close();
  } catch (...) {  // a destructor must not throw; owners call close() to hear of errors
  }
}

template <class T>
void H5Appender<T>::append(const T* record) {
  if (!ds_.valid()) throw Error("cannot append to dataset " + where_ + ": it was closed");
  held_.insert(held_.end(), record, record + record_size_);
  ++count_;
  if (count_ - written_ == records_per_chunk_) write_held();
}

template <class T>
void H5Appender<T>::write_held() {
  const hsize_t n = count_ - written_;
  if (n == 0) return;
  const Hdf5Api& h = hdf5_api();
  try {
    std::vector<hsize_t> dims{count_}, offset{written_}, count{n};
    for (auto d : record_dims_) {
      dims.push_back(d);
      offset.push_back(0);
      count.push_back(d);
    }
    h5_check(h.H5Dset_extent(ds_.get(), dims.data()), "H5Dset_extent");
    H5Id fspace(h5_check(h.H5Dget_space(ds_.get()), "H5Dget_space"));
    h5_check(h.H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, offset.data(), nullptr, count.data(), nullptr),
             "H5Sselect_hyperslab");
    H5Id mspace(h5_check(h.H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr), "H5Screate_simple"));
    h5_check(h.H5Dwrite(ds_.get(), h5_type<T>(h), mspace.get(), fspace.get(), H5P_DEFAULT, held_.data()), "H5Dwrite");
  } catch (const Hdf5Exception& e) {
    throw Error("cannot append to dataset " + where_ + ": " + hdf5_failure(e, file_path_));
  }
  written_ = count_;
  held_.clear();
}

template <class T>
void H5Appender<T>::close() {
  if (!ds_.valid()) return;
  write_held();
  try {
    h5_check(ds_.close(), "H5Dclose");
  } catch (const Hdf5Exception& e) {
    throw Error("cannot close dataset " + where_ + ": " + hdf5_failure(e, file_path_));
  }
}

template class H5Appender<float>;
template class H5Appender<double>;
template class H5Appender<std::uint8_t>;
template class H5Appender<std::uint16_t>;
template class H5Appender<std::int8_t>;
template class H5Appender<std::int32_t>;
template class H5Appender<std::int64_t>;

// -------------------------------------------------------------------- reader
H5Reader::H5Reader(const std::string& path, bool probe) : path_(path) {
  hdf5_quiet();
  try {
    // A damaged file is refused before libhdf5 can crash on it.
    file_ = probe ? hdf5_open_read(path)
                  : H5Id(h5_check(hdf5_api().H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "H5Fopen"));
  } catch (const Hdf5Exception& e) {
    throw Error("cannot open HDF5 file '" + path + "' (missing, or not HDF5): " + hdf5_failure(e, ""));
  }
}

bool H5Reader::exists(const std::string& name) const { return hdf5_path_exists(file_.get(), name); }

std::vector<hsize_t> H5Reader::dims(const std::string& name) const {
  if (!exists(name)) throw Error("'" + path_ + "' has no dataset '" + name + "'");
  const Hdf5Api& h = hdf5_api();
  // Found by fuzz_checkpoint (issue 15): a group or a non-simple dataspace where a
  // dataset is expected must not escape as an HDF5 failure.
  try {
    H5Id ds(h5_check(h.H5Dopen2(file_.get(), name.c_str(), H5P_DEFAULT), "H5Dopen2"));
    H5Id sp(h5_check(h.H5Dget_space(ds.get()), "H5Dget_space"));
    const int rank = h5_check(h.H5Sget_simple_extent_ndims(sp.get()), "H5Sget_simple_extent_ndims");
    std::vector<hsize_t> d(static_cast<std::size_t>(rank));
    h5_check(h.H5Sget_simple_extent_dims(sp.get(), d.data(), nullptr), "H5Sget_simple_extent_dims");
    return d;
  } catch (const Hdf5Exception& e) {
    throw Error("'" + path_ + "': '" + name + "' is not a readable dataset: " + hdf5_failure(e, ""));
  }
}

template <class T>
std::vector<T> H5Reader::read(const std::string& name, std::vector<hsize_t>* dims_out) const {
  const auto d = dims(name);
  // A damaged or hostile file can declare any shape (found by fuzz_checkpoint: an
  // 81 GB particle array). A whole-dataset read must fit in this machine's memory;
  // the product is taken in double so that it cannot wrap.
  double bytes = sizeof(T);
  for (auto x : d) bytes *= static_cast<double>(x);
  const double memory = static_cast<double>(sysconf(_SC_PHYS_PAGES)) * static_cast<double>(sysconf(_SC_PAGE_SIZE));
  if (memory > 0 && bytes > memory)
    throw Error("cannot read dataset '" + name + "' of '" + path_ + "': its shape declares " +
                std::to_string(static_cast<long long>(bytes / (1 << 20))) + " MiB, more than this machine's memory (" +
                std::to_string(static_cast<long long>(memory / (1 << 20))) + " MiB); the file is damaged or not shakelab's");
  std::size_t n = 1;
  for (auto x : d) n *= static_cast<std::size_t>(x);
  std::vector<T> out(n);
  const Hdf5Api& h = hdf5_api();
  try {
    if (n) {
      H5Id ds(h5_check(h.H5Dopen2(file_.get(), name.c_str(), H5P_DEFAULT), "H5Dopen2"));
      // Damaged deflate chunks are refused before libhdf5 decodes them (hdf5_chunks.hpp).
      ChunkCheck(ds.get(), "dataset '" + name + "' of '" + path_ + "'").check_all();
      h5_check(h.H5Dread(ds.get(), h5_type<T>(h), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), "H5Dread");
    }
  } catch (const Hdf5Exception& e) {
    throw Error("cannot read dataset '" + name + "' of '" + path_ + "': " + hdf5_failure(e, path_));
  }
  if (dims_out) *dims_out = d;
  return out;
}
template std::vector<float> H5Reader::read<float>(const std::string&, std::vector<hsize_t>*) const;
template std::vector<double> H5Reader::read<double>(const std::string&, std::vector<hsize_t>*) const;
template std::vector<std::uint8_t> H5Reader::read<std::uint8_t>(const std::string&, std::vector<hsize_t>*) const;
template std::vector<std::uint16_t> H5Reader::read<std::uint16_t>(const std::string&, std::vector<hsize_t>*) const;
template std::vector<std::int8_t> H5Reader::read<std::int8_t>(const std::string&, std::vector<hsize_t>*) const;
template std::vector<std::int32_t> H5Reader::read<std::int32_t>(const std::string&, std::vector<hsize_t>*) const;
template std::vector<std::int64_t> H5Reader::read<std::int64_t>(const std::string&, std::vector<hsize_t>*) const;

namespace {
// The text of a string dataset or attribute of type `type` and shape `space`, read by
// `read(memory type, buffer)`: a variable-length string must be a single one; a
// fixed-length one is read whole (all its elements) and ends at the first NUL, as
// libhdf5's C++ API reads it.
template <class Read>
std::string read_text(const Hdf5Api& h, hid_t type, hid_t space, Read read) {
  if (h5_check(h.H5Tget_class(type), "H5Tget_class") != H5T_STRING) throw Hdf5Exception("not a string type");
  const hssize_t n = h5_check(h.H5Sget_simple_extent_npoints(space), "H5Sget_simple_extent_npoints");
  if (h5_check(h.H5Tis_variable_str(type), "H5Tis_variable_str") > 0) {
    if (n != 1) throw Hdf5Exception("a variable-length string of " + std::to_string(n) + " elements, expected one");
    char* s = nullptr;
    h5_check(read(type, static_cast<void*>(&s)), "read");
    std::string out = s != nullptr ? s : "";
    h.H5Dvlen_reclaim(type, space, H5P_DEFAULT, &s);
    return out;
  }
  const std::size_t bytes = h.H5Tget_size(type) * static_cast<std::size_t>(n);
  if (bytes == 0) return {};
  std::vector<char> buf(bytes + 1, '\0');
  h5_check(read(type, static_cast<void*>(buf.data())), "read");
  return std::string(buf.data());
}
}  // namespace

std::string H5Reader::read_string(const std::string& name) const {
  if (!exists(name)) throw Error("'" + path_ + "' has no dataset '" + name + "'");
  const Hdf5Api& h = hdf5_api();
  try {
    H5Id ds(h5_check(h.H5Dopen2(file_.get(), name.c_str(), H5P_DEFAULT), "H5Dopen2"));
    H5Id type(h5_check(h.H5Dget_type(ds.get()), "H5Dget_type"));
    H5Id space(h5_check(h.H5Dget_space(ds.get()), "H5Dget_space"));
    return read_text(h, type.get(), space.get(), [&](hid_t t, void* buf) {
      return h.H5Dread(ds.get(), t, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
    });
  } catch (const Hdf5Exception& e) {
    throw Error("'" + path_ + "': '" + name + "' is not a readable string dataset: " + hdf5_failure(e, ""));
  }
}

namespace {
H5Id open_attr(const Hdf5Api& h, hid_t f, const std::string& obj, const std::string& attr, const std::string& path) {
  // A group or a dataset alike.
  H5Id o(h.H5Oopen(f, obj.c_str(), H5P_DEFAULT));
  H5Id a(o.valid() ? h.H5Aopen(o.get(), attr.c_str(), H5P_DEFAULT) : -1);
  if (!a.valid()) throw Error("'" + path + "': '" + obj + "' has no attribute '" + attr + "'");
  return a;
}

hssize_t attr_points(const Hdf5Api& h, hid_t a) {
  H5Id sp(h5_check(h.H5Aget_space(a), "H5Aget_space"));
  return h5_check(h.H5Sget_simple_extent_npoints(sp.get()), "H5Sget_simple_extent_npoints");
}
}  // namespace

bool H5Reader::has_attr(const std::string& obj, const std::string& attr) const {
  if (obj != "/" && !exists(obj)) return false;
  const Hdf5Api& h = hdf5_api();
  const H5Id o(h.H5Oopen(file_.get(), obj.c_str(), H5P_DEFAULT));
  return o.valid() && h.H5Aexists(o.get(), attr.c_str()) > 0;
}
double H5Reader::attr_double(const std::string& obj, const std::string& attr) const {
  const Hdf5Api& h = hdf5_api();
  double v = 0;
  try {
    const H5Id a = open_attr(h, file_.get(), obj, attr, path_);
    if (attr_points(h, a.get()) != 1) throw Error("'" + path_ + "': attribute '" + obj + ":" + attr + "' is not a scalar");
    h5_check(h.H5Aread(a.get(), h.H5T_NATIVE_DOUBLE_g, &v), "H5Aread");
  } catch (const Hdf5Exception& e) {
    throw Error("'" + path_ + "': attribute '" + obj + ":" + attr + "' is not a number: " + hdf5_failure(e, ""));
  }
  return v;
}
std::int64_t H5Reader::attr_int(const std::string& obj, const std::string& attr) const {
  const Hdf5Api& h = hdf5_api();
  std::int64_t v = 0;
  try {
    const H5Id a = open_attr(h, file_.get(), obj, attr, path_);
    if (attr_points(h, a.get()) != 1) throw Error("'" + path_ + "': attribute '" + obj + ":" + attr + "' is not a scalar");
    h5_check(h.H5Aread(a.get(), h.H5T_NATIVE_INT64_g, &v), "H5Aread");
  } catch (const Hdf5Exception& e) {
    throw Error("'" + path_ + "': attribute '" + obj + ":" + attr + "' is not an integer: " + hdf5_failure(e, ""));
  }
  return v;
}
std::string H5Reader::attr_string(const std::string& obj, const std::string& attr) const {
  const Hdf5Api& h = hdf5_api();
  try {
    const H5Id a = open_attr(h, file_.get(), obj, attr, path_);
    H5Id type(h5_check(h.H5Aget_type(a.get()), "H5Aget_type"));
    H5Id space(h5_check(h.H5Aget_space(a.get()), "H5Aget_space"));
    return read_text(h, type.get(), space.get(), [&](hid_t t, void* buf) { return h.H5Aread(a.get(), t, buf); });
  } catch (const Hdf5Exception& e) {
    throw Error("'" + path_ + "': attribute '" + obj + ":" + attr + "' is not a string: " + hdf5_failure(e, ""));
  }
}
std::vector<double> H5Reader::attr_doubles(const std::string& obj, const std::string& attr) const {
  const Hdf5Api& h = hdf5_api();
  try {
    const H5Id a = open_attr(h, file_.get(), obj, attr, path_);
    const hssize_t n = attr_points(h, a.get());
    std::vector<double> v(static_cast<std::size_t>(n));
    if (n) h5_check(h.H5Aread(a.get(), h.H5T_NATIVE_DOUBLE_g, v.data()), "H5Aread");
    return v;
  } catch (const Hdf5Exception& e) {
    throw Error("'" + path_ + "': attribute '" + obj + ":" + attr + "' is not a list of numbers: " + hdf5_failure(e, ""));
  }
}

}  // namespace shakelab::core
