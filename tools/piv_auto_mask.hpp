#pragma once
// --mask auto for `shakelab piv`: the base plate and below (per pair, from the base
// detected in both frames), the side walls (first frame), and static structures
// (temporal s.d. over the movie, or the weaker single-pair test), combined with a
// user mask image: "--mask auto" or "--mask auto,FILE". See
// shakelab/vision/auto_mask.hpp for the criteria.
#include <memory>
#include <string>

#include "common.hpp"
#include "shakelab/vision/auto_mask.hpp"

namespace shakelab::tools {

// True for "auto" and "auto,FILE"; sets `user_file` to FILE (or empty).
bool is_auto_mask(const std::string& spec, std::string& user_file);

class AutoMasker {
 public:
  // Movie: reads the selected frames once for the temporal statistics (a separate
  // pass). Pair: pass in = nullptr. `user` may be empty.
  AutoMasker(const InputOptions* in, int width, int height, vision::Image<std::uint8_t> user,
             vision::AutoMaskOptions options);
  // The mask for the pair (a, b), images in [0, 1]. Valid until the next call.
  const vision::Image<std::uint8_t>& for_pair(const vision::Image<float>& a, const vision::Image<float>& b);
  // "base row 231.4 px, walls 8/1008, 12.3 % static" for the log.
  std::string describe() const;

 private:
  int width_, height_;
  vision::Image<std::uint8_t> user_, statics_, mask_;
  vision::AutoMaskOptions opt_;
  bool movie_ = false, have_walls_ = false;
  vision::Walls walls_;
  double last_base_ = std::nan("");
};

}  // namespace shakelab::tools
