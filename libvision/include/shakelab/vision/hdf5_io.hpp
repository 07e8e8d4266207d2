#pragma once
// Moved to the core (shakelab::core, libvision/core/): the names stay available in
// shakelab::vision so that existing code works. New code includes
// "shakelab/core/hdf5_io.hpp".
#include "shakelab/core/hdf5_io.hpp"

namespace shakelab::vision {
using core::Attr;
using core::Attrs;
using core::AttrValue;
using core::H5Appender;
using core::H5Reader;
using core::H5Writer;
using core::hdf5_path_exists;
using core::join_command_line;
using core::Provenance;
using core::shakelab_version;
}  // namespace shakelab::vision
