#pragma once
// Moved to the core (shakelab::core, libvision/core/): kept so that existing
// includes work. New code includes "shakelab/core/error.hpp".
#include "shakelab/core/error.hpp"
