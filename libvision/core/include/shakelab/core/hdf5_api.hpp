#pragma once
// libhdf5's C API, loaded on first use (issue 14, start-up).
//
// Debian's libhdf5 pulls in about 40 libraries (libcurl, OpenSSL, GnuTLS, Kerberos,
// LDAP, SASL for its ROS3 driver): loading them was most of the start-up time of every
// shakelab command, `--help` included. So no shakelab program or library links
// libhdf5: the first call of hdf5_api() opens it with dlopen and fills a table of its
// functions (dlsym), and code that calls libhdf5 calls through that table:
//   const core::Hdf5Api& h5 = core::hdf5_api();
//   core::H5Id f(core::h5_check(h5.H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT), "H5Fopen"));
// The members carry the C functions' own names and types (decltype of the declaration
// in <hdf5.h>), so the calls read as libhdf5's documentation writes them and the
// compiler checks every argument.
//
// The library file: the soname of the libhdf5 CMake found at configure time
// (SHAKELAB_HDF5_SONAME, e.g. libhdf5_serial.so.103), then that file's full path;
// the environment variable SHAKELAB_HDF5_LIBRARY replaces both (tests, other builds).
// A library that cannot be loaded, lacks a function of the table or is another major
// or minor version than the headers (structures such as H5O_info_t change between
// 1.10 and 1.12) is a shakelab::Error naming the library and the reason.
//
// Only for implementation files that call libhdf5 (core's HDF5 helpers, the frame
// source's HDF5 stacks, the simulation file): after <hdf5.h> this header empties the
// macros H5CHECK and H5OPEN, through which libhdf5's headers call H5check_version()
// and H5open() before every use of a flag such as H5F_ACC_TRUNC: those are not linked
// (the library is open once the table exists). The headers' predefined identifiers
// (H5T_NATIVE_DOUBLE, H5P_DATASET_CREATE, H5E_NOSPACE, ...) are variables of the
// library: use the table's copies (h5.H5T_NATIVE_DOUBLE_g, ...), read after H5open();
// the macros would not link.
#include <hdf5.h>

#undef H5CHECK
#define H5CHECK
#undef H5OPEN
#define H5OPEN

#include "shakelab/core/hdf5_handle.hpp"

// The functions shakelab calls. A new call is added here (and nowhere else).
#define SHAKELAB_HDF5_FUNCTIONS(X)                                                                   \
  X(H5open) X(H5get_libversion)                                                                    \
  X(H5Eset_auto2) X(H5Ewalk2) X(H5Ecreate_stack) X(H5Epush2) X(H5Eclose_stack)                     \
  X(H5Iget_type) X(H5Iis_valid) X(H5Iinc_ref) X(H5Idec_ref) X(H5Iget_file_id)                                   \
  X(H5Fcreate) X(H5Fopen) X(H5Fclose) X(H5Fflush) X(H5Fget_obj_count) X(H5Fget_obj_ids)            \
  X(H5Fget_intent) X(H5Fget_filesize)                                                              \
  X(H5Lexists) X(H5Ldelete) X(H5Lget_name_by_idx) X(H5Lvisit)                                      \
  X(H5Oopen) X(H5Oclose) X(H5Oget_info2) X(H5Oget_info_by_name2) X(H5Oget_info_by_idx2)            \
  X(H5Gcreate2) X(H5Gclose) X(H5Gget_info)                                                         \
  X(H5Dcreate2) X(H5Dopen2) X(H5Dclose) X(H5Dwrite) X(H5Dread) X(H5Dget_space) X(H5Dget_type)      \
  X(H5Dset_extent) X(H5Dget_create_plist) X(H5Dget_num_chunks) X(H5Dget_chunk_storage_size)        \
  X(H5Dget_storage_size) X(H5Dread_chunk) X(H5Dvlen_reclaim)                                       \
  X(H5Aexists) X(H5Adelete) X(H5Acreate2) X(H5Aopen) X(H5Awrite) X(H5Aread) X(H5Aclose)            \
  X(H5Aget_space) X(H5Aget_type) X(H5Aget_storage_size) X(H5Aiterate2)                             \
  X(H5Screate) X(H5Screate_simple) X(H5Sclose) X(H5Sget_simple_extent_ndims)                       \
  X(H5Sget_simple_extent_dims) X(H5Sget_simple_extent_npoints) X(H5Sselect_hyperslab)              \
  X(H5Tcopy) X(H5Tset_size) X(H5Tclose) X(H5Tget_class) X(H5Tget_size) X(H5Tis_variable_str)      \
  X(H5Tget_order) X(H5Tget_sign)                                                                   \
  X(H5Pcreate) X(H5Pclose) X(H5Pset_chunk) X(H5Pset_shuffle) X(H5Pset_deflate) X(H5Pset_fill_value)  \
  X(H5Pset_create_intermediate_group) X(H5Pget_layout) X(H5Pget_nfilters) X(H5Pget_filter2)        \
  X(H5Pget_chunk)

// The library's predefined identifiers shakelab uses (variables named <macro>_g, or
// H5P_CLS_<class>_ID_g for property list classes), valid after H5open().
#define SHAKELAB_HDF5_IDS(X)                                                                        \
  X(H5T_NATIVE_FLOAT_g) X(H5T_NATIVE_DOUBLE_g) X(H5T_NATIVE_INT_g) X(H5T_NATIVE_INT8_g)            \
  X(H5T_NATIVE_UINT8_g) X(H5T_NATIVE_UINT16_g) X(H5T_NATIVE_INT32_g) X(H5T_NATIVE_UINT32_g)        \
  X(H5T_NATIVE_INT64_g) X(H5T_NATIVE_UINT64_g) X(H5T_C_S1_g)                                       \
  X(H5P_CLS_DATASET_CREATE_ID_g) X(H5P_CLS_LINK_CREATE_ID_g)                                       \
  X(H5E_ERR_CLS_g) X(H5E_ARGS_g) X(H5E_BADVALUE_g) X(H5E_NOSPACE_g) X(H5E_CANTALLOC_g)

namespace shakelab::core {

struct Hdf5Api {
#define SHAKELAB_HDF5_FUNCTION(name) decltype(&::name) name = nullptr;
  SHAKELAB_HDF5_FUNCTIONS(SHAKELAB_HDF5_FUNCTION)
#undef SHAKELAB_HDF5_FUNCTION
#define SHAKELAB_HDF5_ID(name) hid_t name = -1;
  SHAKELAB_HDF5_IDS(SHAKELAB_HDF5_ID)
#undef SHAKELAB_HDF5_ID
  std::string library;  // the file that was loaded (as passed to dlopen)
};

// The table, loading libhdf5 on the first call (thread-safe; afterwards a plain
// read). Throws shakelab::Error when the library cannot be used (see above); a
// later call tries again.
const Hdf5Api& hdf5_api();

// Whether hdf5_api() has loaded the library in this process (for tests and
// benchmarks of the start-up path; loads nothing).
bool hdf5_loaded();

}  // namespace shakelab::core
