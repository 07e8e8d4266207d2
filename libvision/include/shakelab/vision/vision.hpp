#pragma once
// Umbrella header for libvision.
#include "shakelab/vision/binarize.hpp"
#include "shakelab/vision/error.hpp"
#include "shakelab/vision/frame.hpp"
#include "shakelab/vision/frame_sink.hpp"
#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/hdf5_io.hpp"
#include "shakelab/vision/image.hpp"
#include "shakelab/vision/output_file.hpp"
#include "shakelab/vision/parse.hpp"
#include "shakelab/vision/profile.hpp"
#include "shakelab/vision/symmetry.hpp"
#include "shakelab/vision/synthetic.hpp"
