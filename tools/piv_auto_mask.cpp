#include "piv_auto_mask.hpp"

#include <algorithm>
#include <cstdio>

namespace shakelab::tools {

bool is_auto_mask(const std::string& spec, std::string& user_file) {
  user_file.clear();
  if (spec == "auto") return true;
  if (spec.rfind("auto,", 0) == 0) {
    user_file = spec.substr(5);
    return true;
  }
  return false;
}

namespace {
void unit_float(const vision::Frame& f, vision::Image<float>& out) {
  out.resize(f.width(), f.height());
  const float s = static_cast<float>(1.0 / f.max_level());
  for (int y = 0; y < f.height(); ++y)
    for (int x = 0; x < f.width(); ++x) out(x, y) = f.pixels(x, y) * s;
}
}  // namespace

AutoMasker::AutoMasker(const InputOptions* in, int width, int height, vision::Image<std::uint8_t> user,
                       vision::AutoMaskOptions options)
    : width_(width), height_(height), user_(std::move(user)), opt_(options), movie_(in != nullptr) {
  opt_.validate();
  if (movie_ && opt_.statics) {
    // Temporal statistics over the selected frames: one extra read of the movie.
    auto src = open_input(*in);
    vision::TemporalStats stats;
    vision::Frame f;
    vision::Image<float> img;
    while (src->next(f)) {
      unit_float(f, img);
      stats.add(img.view());
    }
    if (stats.count() >= 2) statics_ = vision::static_mask_from_std(stats.std_dev(), opt_.static_sd);
  }
}

const vision::Image<std::uint8_t>& AutoMasker::for_pair(const vision::Image<float>& a, const vision::Image<float>& b) {
  if (!have_walls_) {
    walls_ = vision::detect_walls(a.view());
    have_walls_ = true;
  }
  if (!movie_ && opt_.statics) statics_ = vision::static_mask_from_pair(a, b, opt_);
  // The plate's highest position over the pair: the lower row number of the two.
  double base = std::nan("");
  if (opt_.base) {
    const vision::BaseOptions bo;
    const auto ba = vision::detect_base(a.view(), walls_, bo), bb = vision::detect_base(b.view(), walls_, bo);
    if (ba.found && bb.found) base = std::min(ba.row_px, bb.row_px);
    else if (ba.found) base = ba.row_px;
    else if (bb.found) base = bb.row_px;
  }
  last_base_ = base;
  vision::compose_mask(mask_, width_, height_, statics_.empty() ? nullptr : &statics_, &walls_, base,
                       user_.empty() ? nullptr : &user_, opt_);
  return mask_;
}

std::string AutoMasker::describe() const {
  char buf[256];
  std::size_t st = 0;
  for (std::size_t i = 0; i < statics_.size(); ++i) st += statics_.data()[i] != 0;
  std::snprintf(buf, sizeof buf, "auto mask: base %s, walls %s/%s, %.1f %% static (%s)",
                std::isfinite(last_base_) ? (std::to_string(last_base_).substr(0, 6) + " px (last pair)").c_str() : "not found",
                walls_.left_found ? std::to_string(walls_.left_px).c_str() : "-",
                walls_.right_found ? std::to_string(walls_.right_px).c_str() : "-",
                statics_.empty() ? 0.0 : 100.0 * static_cast<double>(st) / static_cast<double>(statics_.size()),
                movie_ ? "temporal s.d." : "single-pair test");
  return buf;
}

}  // namespace shakelab::tools
