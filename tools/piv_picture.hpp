#pragma once
// Pictures of PIV fields shared by `shakelab piv` and `shakelab compare`.
#include <opencv2/core.hpp>
#include <string>

#include "shakelab/piv/analysis.hpp"
#include "shakelab/piv/field.hpp"

namespace shakelab::tools {

// Arrows coloured by speed over the (dimmed) frame, beside a vorticity map; the
// arrow length is arrow_scale px per px/frame (0 = auto: the 90th-percentile arrow
// is 1.5 grid steps long). Colour (BGR) picture.
cv::Mat render_field(const piv::FloatImage& frame, const piv::VectorField& f, const std::string& title,
                     double arrow_scale);
// The automatic arrow scale render_field uses for this field on a width x height frame.
double auto_arrow_scale(int width, int height, const piv::VectorField& f);

}  // namespace shakelab::tools
