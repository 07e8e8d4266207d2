#pragma once
// Binary pixel images: threshold selection (Otsu, fixed, local mean), optional
// background subtraction, and small morphological clean-up.
//
// Output convention: 255 = particle (foreground), 0 = background.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "shakelab/vision/frame.hpp"
#include "shakelab/vision/image.hpp"

namespace shakelab::vision {

enum class ThresholdMethod { kOtsu, kFixed, kAdaptive };
ThresholdMethod parse_threshold_method(const std::string& name);  // "otsu", "fixed", "adaptive"
const char* to_string(ThresholdMethod m);

struct BinarizeOptions {
  ThresholdMethod method = ThresholdMethod::kOtsu;
  // kFixed: level as a fraction of full scale (0..1); pixels above it are particles.
  double level = 0.5;
  // kAdaptive: side of the square neighbourhood (odd, px) and offset below its mean
  // (fraction of full scale) that a pixel must exceed.
  int block_px = 31;
  double offset = 0.0;
  // Dark particles on a bright background.
  bool invert = false;
  // Morphological opening then closing with disks of these radii (0 = none): removes
  // isolated noise pixels and fills pinholes in particle images.
  int open_radius_px = 0;
  int close_radius_px = 0;
  // Throws shakelab::Error naming the option (CLI spelling) and the rule broken.
  void validate() const;
};

// Histogram with 2^bit_depth bins.
std::vector<std::uint64_t> histogram(ImageView<std::uint16_t> image, int bit_depth);
// Otsu (1979): the level t maximising between-class variance; pixels > t are one
// class. Returns 0 for an empty or single-valued histogram.
int otsu_level(const std::vector<std::uint64_t>& hist);

// Binarize one frame. `level_used` (optional) receives the threshold in grey levels
// (kAdaptive: NaN, the level varies).
void binarize(ImageView<std::uint16_t> image, int bit_depth, const BinarizeOptions& options,
              Image<std::uint8_t>& out, double* level_used = nullptr);

// |image - background| per pixel (same depth). Static parts of the scene (walls,
// base, stuck particles) vanish; moving particles remain whichever their polarity.
void subtract_background(ImageView<std::uint16_t> image, ImageView<std::uint16_t> background,
                         Image<std::uint16_t>& out);

// Per-pixel median of the given frames (all of one size).
Image<std::uint16_t> median_image(const std::vector<Image<std::uint16_t>>& frames);

// The per-frame preparation the commands share: optional background subtraction,
// then thresholding, with buffers reused from frame to frame. Not thread-safe (one
// per thread); views returned stay valid until the next call.
class FrameBinarizer {
 public:
  explicit FrameBinarizer(BinarizeOptions options,
                          std::optional<Image<std::uint16_t>> background = std::nullopt);
  // The frame after background subtraction (the frame itself without a background).
  ImageView<std::uint16_t> prepare(const Frame& frame);
  // prepare() then binarize(); level_used as in binarize().
  const Image<std::uint8_t>& binarize(const Frame& frame, double* level_used = nullptr);
  const BinarizeOptions& options() const { return options_; }

 private:
  BinarizeOptions options_;
  std::optional<Image<std::uint16_t>> background_;
  Image<std::uint16_t> difference_;
  Image<std::uint8_t> binary_;
};

}  // namespace shakelab::vision
