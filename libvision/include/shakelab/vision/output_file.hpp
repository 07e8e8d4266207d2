#pragma once
// Moved to the core (shakelab::core, libvision/core/): the names stay available in
// shakelab::vision. New code includes "shakelab/core/output_file.hpp".
#include "shakelab/core/output_file.hpp"

namespace shakelab::vision {
using core::OutputFile;
using core::partial_path;
}  // namespace shakelab::vision
