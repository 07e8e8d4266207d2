#pragma once
// Owning handles of libhdf5 objects and the exception of a failed libhdf5 call.
//
// libhdf5 is not linked into shakelab's programs: it is loaded on first use
// (hdf5_api.hpp, issue 14: its ~40 dependent libraries cost more start-up time than
// anything else). This header needs only libhdf5's basic types (hid_t, herr_t,
// hsize_t), so the headers of the HDF5 helpers can include it without the whole API.
#include <H5Ipublic.h>

#include <functional>
#include <stdexcept>
#include <string>

namespace shakelab::core {

// A failed libhdf5 call: what() is "<call> failed" (e.g. "H5Dwrite failed"). Code that
// calls libhdf5 throws it with h5_check and catches it where the file is known, turning
// it into a shakelab::Error with hdf5_failure() (hdf5_io.hpp), which adds the OS reason.
class Hdf5Exception : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// `r`, or Hdf5Exception("<call> failed") when it is negative (libhdf5's failure value for
// identifiers, herr_t and htri_t alike).
template <class R>
R h5_check(R r, const char* call) {
  if (r < 0) throw Hdf5Exception(std::string(call) + " failed");
  return r;
}

// Closes any libhdf5 identifier with its class's close call (H5Fclose, H5Dclose,
// H5Sclose, ...). Returns the call's result; negative when it failed.
herr_t hdf5_close(hid_t id) noexcept;

// Loads libhdf5 now (hdf5_api.hpp), as its first use would, and swallows a failure
// (the first real use then tries again and reports it). The body of the background
// thread below (hdf5_preload_in_background), so that the ~40 libraries load while the
// command reads its inputs. Returns whether the library is loaded.
bool hdf5_preload() noexcept;

// Runs `first` (may be empty; its exceptions are swallowed), then hdf5_preload, on a
// background thread owned here: a command calls it once it knows it will touch an
// HDF5 file. Joins the previous such thread first. hdf5_probe joins the thread
// before it forks (hdf5_probe.hpp: a child forked while this thread frees what it used
// could block under AddressSanitizer), and so does the end of the process.
void hdf5_preload_in_background(std::function<void()> first);
// Waits for the background thread (if any, and if not called from it).
void hdf5_preload_join() noexcept;

// An owned libhdf5 identifier (file, group, dataset, dataspace, datatype, attribute,
// property list), closed when the handle goes. Invalid (-1) by default or when made
// from a failed call's result.
class H5Id {
 public:
  H5Id() = default;
  explicit H5Id(hid_t id) : id_(id) {}
  H5Id(H5Id&& o) noexcept : id_(o.release()) {}
  H5Id& operator=(H5Id&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = o.release();
    }
    return *this;
  }
  H5Id(const H5Id&) = delete;
  H5Id& operator=(const H5Id&) = delete;
  ~H5Id() { reset(); }

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  // Gives up ownership.
  hid_t release() {
    const hid_t id = id_;
    id_ = -1;
    return id;
  }
  // Closes now (errors ignored: destructors and unwinding).
  void reset() {
    if (id_ >= 0) hdf5_close(id_);
    id_ = -1;
  }
  // Closes now; the result of the close call (a file's close writes what is buffered,
  // so a writer checks it). 0 when there was nothing to close.
  herr_t close() {
    const hid_t id = release();
    return id >= 0 ? hdf5_close(id) : 0;
  }

 private:
  hid_t id_ = -1;
};

}  // namespace shakelab::core
