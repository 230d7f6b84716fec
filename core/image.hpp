#pragma once
// Plain row-major images; (0,0) is the top-left pixel.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace hvs {

struct Rgb8 {
  uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb8&) const = default;
};

struct Rgba8 {
  uint8_t r = 0, g = 0, b = 0, a = 0;
  bool operator==(const Rgba8&) const = default;
};

/// Pixel rectangle: columns [u0, u0 + width), rows [v0, v0 + height). The one rectangle of hvs: render tiles,
/// segments' bounding boxes, the service's regions of interest.
struct Rect {
  int u0 = 0, v0 = 0, width = 0, height = 0;
  bool empty() const { return width <= 0 || height <= 0; }
  long area() const { return empty() ? 0 : static_cast<long>(width) * height; }
  bool operator==(const Rect&) const = default;
};

template <typename T>
struct Image {
  int width = 0;
  int height = 0;
  std::vector<T> data;  ///< width * height pixels, row-major

  Image() = default;
  Image(int w, int h, T fill = T{}) : width(w), height(h), data(static_cast<size_t>(w) * h, fill) {}

  bool empty() const { return data.empty(); }
  T& at(int u, int v) { return data[static_cast<size_t>(v) * width + u]; }
  const T& at(int u, int v) const { return data[static_cast<size_t>(v) * width + u]; }
};

using DepthImage = Image<float>;  ///< metres along +z, 0 = not measured / empty
using ColorImage = Image<Rgb8>;   ///< 8-bit sRGB

}  // namespace hvs
