#include "shakelab/vision/binarize.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace shakelab::vision {

ThresholdMethod parse_threshold_method(const std::string& name) {
  if (name == "otsu") return ThresholdMethod::kOtsu;
  if (name == "fixed") return ThresholdMethod::kFixed;
  if (name == "adaptive") return ThresholdMethod::kAdaptive;
  throw Error("BinarizeOptions::method '" + name + "': expected otsu, fixed or adaptive");
}

const char* to_string(ThresholdMethod m) {
  switch (m) {
    case ThresholdMethod::kOtsu: return "otsu";
    case ThresholdMethod::kFixed: return "fixed";
    case ThresholdMethod::kAdaptive: return "adaptive";
  }
  return "?";
}

void BinarizeOptions::validate() const {
  if (method == ThresholdMethod::kFixed && !(level >= 0.0 && level <= 1.0))
    throw Error("BinarizeOptions::level = " + std::to_string(level) +
                ": expected a fraction of full scale between 0 and 1");
  if (method == ThresholdMethod::kAdaptive && (block_px < 3 || block_px % 2 == 0))
    throw Error("BinarizeOptions::block_px = " + std::to_string(block_px) + ": expected an odd size >= 3 px");
  if (!(offset >= -1.0 && offset <= 1.0))
    throw Error("BinarizeOptions::offset = " + std::to_string(offset) + ": expected a fraction between -1 and 1");
  if (open_radius_px < 0 || open_radius_px > 50)
    throw Error("BinarizeOptions::open_radius_px = " + std::to_string(open_radius_px) + ": expected a radius 0..50 px");
  if (close_radius_px < 0 || close_radius_px > 50)
    throw Error("BinarizeOptions::close_radius_px = " + std::to_string(close_radius_px) + ": expected a radius 0..50 px");
}

std::vector<std::uint64_t> histogram(ImageView<std::uint16_t> image, int bit_depth) {
  SHAKELAB_ASSERT(bit_depth >= 1 && bit_depth <= 16);
  const std::uint32_t bins = 1u << bit_depth;
  std::vector<std::uint64_t> h(bins, 0);
  for (int y = 0; y < image.height(); ++y) {
    const auto* r = image.row(y);
    for (int x = 0; x < image.width(); ++x) ++h[std::min<std::uint32_t>(r[x], bins - 1)];
  }
  return h;
}

int otsu_level(const std::vector<std::uint64_t>& hist) {
  // Maximise w0 w1 (mu0 - mu1)^2 over t, classes {<= t} and {> t}.
  double total = 0, sum = 0;
  for (std::size_t i = 0; i < hist.size(); ++i) {
    total += static_cast<double>(hist[i]);
    sum += static_cast<double>(i) * static_cast<double>(hist[i]);
  }
  if (total == 0) return 0;
  double w0 = 0, sum0 = 0, best = -1;
  int best_t = 0;
  for (std::size_t t = 0; t + 1 < hist.size(); ++t) {
    w0 += static_cast<double>(hist[t]);
    sum0 += static_cast<double>(t) * static_cast<double>(hist[t]);
    const double w1 = total - w0;
    if (w0 == 0) continue;
    if (w1 == 0) break;
    const double mu0 = sum0 / w0, mu1 = (sum - sum0) / w1;
    const double between = w0 * w1 * (mu0 - mu1) * (mu0 - mu1);
    // Ties (flat valleys between two modes): take the middle of the plateau.
    if (between > best * (1 + 1e-12)) {
      best = between;
      best_t = static_cast<int>(t);
    }
  }
  // Move to the middle of an empty valley so that t is centred between the modes.
  std::size_t hi = static_cast<std::size_t>(best_t) + 1;
  while (hi < hist.size() && hist[hi] == 0) ++hi;
  return static_cast<int>((static_cast<std::size_t>(best_t) + hi - 1) / 2);
}

namespace {
cv::Mat disk(int r) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1));
}
}  // namespace

void binarize(ImageView<std::uint16_t> image, int bit_depth, const BinarizeOptions& opt,
              Image<std::uint8_t>& out, double* level_used) {
  const int w = image.width(), h = image.height();
  out.resize(w, h);
  const double full = static_cast<double>((1u << bit_depth) - 1u);
  const std::uint8_t on = opt.invert ? 0 : 255, off = opt.invert ? 255 : 0;
  if (opt.method == ThresholdMethod::kAdaptive) {
    cv::Mat src(h, w, CV_16U, const_cast<std::uint16_t*>(image.data()),
                static_cast<std::size_t>(image.stride()) * sizeof(std::uint16_t));
    cv::Mat f, mean;
    src.convertTo(f, CV_32F);
    cv::boxFilter(f, mean, CV_32F, cv::Size(opt.block_px, opt.block_px), cv::Point(-1, -1), true,
                  cv::BORDER_REPLICATE);
    // Particle where the pixel differs from its neighbourhood mean by more than the
    // offset, in the particle's direction (bright, or dark with --invert).
    const float off_levels = static_cast<float>(opt.offset * full);
    for (int y = 0; y < h; ++y) {
      const float* pf = f.ptr<float>(y);
      const float* pm = mean.ptr<float>(y);
      auto* o = out.row(y);
      for (int x = 0; x < w; ++x) {
        const bool particle = opt.invert ? (pf[x] < pm[x] - off_levels) : (pf[x] > pm[x] + off_levels);
        o[x] = particle ? 255 : 0;
      }
    }
    if (level_used) *level_used = std::nan("");
  } else {
    double level;
    if (opt.method == ThresholdMethod::kFixed)
      level = opt.level * full;
    else
      level = otsu_level(histogram(image, bit_depth));
    if (level_used) *level_used = level;
    for (int y = 0; y < h; ++y) {
      const auto* r = image.row(y);
      auto* o = out.row(y);
      for (int x = 0; x < w; ++x) o[x] = (r[x] > level) ? on : off;
    }
  }
  if (opt.open_radius_px > 0 || opt.close_radius_px > 0) {
    cv::Mat m(h, w, CV_8U, out.data());
    if (opt.open_radius_px > 0) cv::morphologyEx(m, m, cv::MORPH_OPEN, disk(opt.open_radius_px));
    if (opt.close_radius_px > 0) cv::morphologyEx(m, m, cv::MORPH_CLOSE, disk(opt.close_radius_px));
  }
}

void subtract_background(ImageView<std::uint16_t> image, ImageView<std::uint16_t> background,
                         Image<std::uint16_t>& out) {
  if (image.width() != background.width() || image.height() != background.height())
    throw Error("background is " + std::to_string(background.width()) + "x" +
                std::to_string(background.height()) + " but frames are " +
                std::to_string(image.width()) + "x" + std::to_string(image.height()));
  out.resize(image.width(), image.height());
  for (int y = 0; y < image.height(); ++y) {
    const auto* a = image.row(y);
    const auto* b = background.row(y);
    auto* o = out.row(y);
    for (int x = 0; x < image.width(); ++x)
      o[x] = static_cast<std::uint16_t>(a[x] > b[x] ? a[x] - b[x] : b[x] - a[x]);
  }
}

Image<std::uint16_t> median_image(const std::vector<Image<std::uint16_t>>& frames) {
  if (frames.empty()) throw Error("median background needs at least one frame");
  const int w = frames[0].width(), h = frames[0].height();
  for (const auto& f : frames)
    if (f.width() != w || f.height() != h) throw Error("background frames differ in size");
  Image<std::uint16_t> out(w, h);
  std::vector<std::uint16_t> v(frames.size());
  const std::size_t mid = v.size() / 2;
  for (std::size_t i = 0; i < out.size(); ++i) {
    for (std::size_t k = 0; k < frames.size(); ++k) v[k] = frames[k].data()[i];
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
    out.data()[i] = v[mid];
  }
  return out;
}

FrameBinarizer::FrameBinarizer(BinarizeOptions options, std::optional<Image<std::uint16_t>> background)
    : options_(options), background_(std::move(background)) {
  options_.validate();
}

ImageView<std::uint16_t> FrameBinarizer::prepare(const Frame& frame) {
  if (!background_) return frame.pixels.view();
  subtract_background(frame.pixels.view(), background_->view(), difference_);
  return difference_.view();
}

const Image<std::uint8_t>& FrameBinarizer::binarize(const Frame& frame, double* level_used) {
  const auto view = prepare(frame);
  vision::binarize(view, frame.bit_depth, options_, binary_, level_used);
  return binary_;
}

}  // namespace shakelab::vision
