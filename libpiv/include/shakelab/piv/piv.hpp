#pragma once
// Umbrella header of libpiv.
#include "shakelab/piv/analysis.hpp"
#include "shakelab/piv/correlator.hpp"
#include "shakelab/piv/evaluate.hpp"
#include "shakelab/piv/field.hpp"
#include "shakelab/piv/field_io.hpp"
#include "shakelab/piv/pair_pipeline.hpp"
#include "shakelab/piv/pair_stream.hpp"
#include "shakelab/piv/synthetic_flow.hpp"
