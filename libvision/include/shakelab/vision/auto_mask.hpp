#pragma once
// Automatic masks for PIV of granular footage (--mask auto): the base plate and
// everything below it (per frame, from the detected base row), the side walls, and
// static structures, combined with a user mask. Masks are 8-bit, nonzero =
// excluded, the size of the frames. Image rows grow downward.
//
// Static structures:
//  * over a movie: pixels whose temporal standard deviation is below static_sd
//    (fraction of full scale). Moving particles change a pixel by their contrast;
//    sensor noise alone stays below the default level (0.02 = 5 grey levels at 8
//    bits; measure your camera's noise and raise it if needed);
//  * from a single pair (weaker: a slow flow and a static structure look alike):
//    pixels where the local mean |A - B| over a pair_box_px box is below
//    pair_diff_factor times what noise alone gives, while the local standard
//    deviation of A is above pair_texture_factor times the noise (textured yet
//    unchanged). The noise s.d. of A - B is estimated from the lower quartile of
//    |A - B|. A displacement d moves a pattern of intensity gradient g by about
//    d g, so flows slower than ~noise / g px per frame are masked as static.
#include <cmath>
#include <cstdint>
#include <limits>

#include "shakelab/vision/base.hpp"
#include "shakelab/vision/image.hpp"

namespace shakelab::vision {

struct AutoMaskOptions {
  bool base = true;     // mask the base plate and below
  bool walls = true;    // mask outside the side walls' inner faces
  bool statics = true;  // mask static structures
  double static_sd = 0.02;         // movie: temporal s.d. threshold, fraction of full scale
  int pair_box_px = 9;             // pair: box for the local statistics (odd)
  double pair_diff_factor = 1.5;   // pair: mean |A - B| below this x noise's
  double pair_texture_factor = 3;  // pair: local s.d. of A above this x noise s.d.
  int margin_px = 1;               // extra rows above the base / columns inside the walls
  // Throws Error naming the field, the value and the rule.
  void validate() const;
};

// Running mean and variance per pixel (Welford), for the movie static test.
class TemporalStats {
 public:
  void add(ImageView<float> frame);
  std::int64_t count() const { return count_; }
  // Population standard deviation per pixel (empty before the first frame).
  Image<float> std_dev() const;

 private:
  std::int64_t count_ = 0;
  Image<double> mean_, m2_;
};

// Static pixels (1) of a movie: temporal s.d. below `level`.
Image<std::uint8_t> static_mask_from_std(const Image<float>& sd, double level);
// Static pixels (1) of a single pair (see above). Images of the same size, [0, 1].
Image<std::uint8_t> static_mask_from_pair(const Image<float>& a, const Image<float>& b, const AutoMaskOptions& opt);

// The mask of one frame or pair: `statics` (may be null) | outside the walls (may be
// null) | rows >= floor(base_row_px) - margin_px (NaN = no base) | `user` (may be
// null; nonzero = masked). Output 255 where masked, 0 elsewhere.
void compose_mask(Image<std::uint8_t>& out, int width, int height, const Image<std::uint8_t>* statics,
                  const Walls* walls, double base_row_px, const Image<std::uint8_t>* user, const AutoMaskOptions& opt);

}  // namespace shakelab::vision
