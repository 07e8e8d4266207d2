#pragma once
// Owning images and non-owning views of single-channel pixels.
//
// Geometry: origin at the top-left pixel, x (column) grows to the right, y (row)
// grows downward, as in every image file. Physical heights (z up) are converted
// explicitly where they are needed (see profile.hpp).
// Strides are in elements, not bytes. Views are checked when they are made.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "shakelab/vision/error.hpp"

namespace shakelab::vision {

// A rectangle in pixel coordinates: x, y of the top-left corner, width, height.
struct Rect {
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
  bool empty() const { return width <= 0 || height <= 0; }
  bool inside(int image_width, int image_height) const {
    return x >= 0 && y >= 0 && width > 0 && height > 0 && x + width <= image_width &&
           y + height <= image_height;
  }
};

template <class T>
class ImageView {
 public:
  ImageView() = default;
  ImageView(const T* data, int width, int height, std::ptrdiff_t stride)
      : data_(data), width_(width), height_(height), stride_(stride) {
    SHAKELAB_ASSERT(width >= 0 && height >= 0 && stride >= width);
    SHAKELAB_ASSERT(data != nullptr || width * height == 0);
  }
  int width() const { return width_; }
  int height() const { return height_; }
  std::ptrdiff_t stride() const { return stride_; }
  const T* data() const { return data_; }
  const T* row(int y) const {
    SHAKELAB_ASSERT(y >= 0 && y < height_);
    return data_ + y * stride_;
  }
  const T& operator()(int x, int y) const {
    SHAKELAB_ASSERT(x >= 0 && x < width_);
    return row(y)[x];
  }
  bool empty() const { return width_ == 0 || height_ == 0; }
  // A sub-view; the rectangle must lie inside this view.
  ImageView sub(const Rect& r) const {
    if (!r.inside(width_, height_)) throw Error("region outside the image");
    return ImageView(data_ + r.y * stride_ + r.x, r.width, r.height, stride_);
  }

 private:
  const T* data_ = nullptr;
  int width_ = 0;
  int height_ = 0;
  std::ptrdiff_t stride_ = 0;
};

template <class T>
class Image {
 public:
  Image() = default;
  Image(int width, int height, T fill = T{})
      : width_(width), height_(height),
        data_(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), fill) {
    SHAKELAB_ASSERT(width >= 0 && height >= 0);
  }
  int width() const { return width_; }
  int height() const { return height_; }
  std::ptrdiff_t stride() const { return width_; }
  bool empty() const { return width_ == 0 || height_ == 0; }
  std::size_t size() const { return data_.size(); }
  T* data() { return data_.data(); }
  const T* data() const { return data_.data(); }
  T* row(int y) {
    SHAKELAB_ASSERT(y >= 0 && y < height_);
    return data_.data() + static_cast<std::ptrdiff_t>(y) * width_;
  }
  const T* row(int y) const {
    SHAKELAB_ASSERT(y >= 0 && y < height_);
    return data_.data() + static_cast<std::ptrdiff_t>(y) * width_;
  }
  T& operator()(int x, int y) {
    SHAKELAB_ASSERT(x >= 0 && x < width_);
    return row(y)[x];
  }
  const T& operator()(int x, int y) const {
    SHAKELAB_ASSERT(x >= 0 && x < width_);
    return row(y)[x];
  }
  ImageView<T> view() const { return ImageView<T>(data_.data(), width_, height_, width_); }
  operator ImageView<T>() const { return view(); }
  void fill(T value) { std::fill(data_.begin(), data_.end(), value); }
  // Reshape without keeping contents; reuses the allocation when it is large enough.
  void resize(int width, int height) {
    width_ = width;
    height_ = height;
    data_.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  }

 private:
  int width_ = 0;
  int height_ = 0;
  std::vector<T> data_;
};

// Copy a view into a fresh owning image.
template <class T>
Image<T> copy_image(ImageView<T> v) {
  Image<T> out(v.width(), v.height());
  for (int y = 0; y < v.height(); ++y) std::copy(v.row(y), v.row(y) + v.width(), out.row(y));
  return out;
}

}  // namespace shakelab::vision
