#pragma once
// Hue, saturation and intensity of a colour, quantised to 8 bits: the one definition shared by the fragment
// shader (shaders/raster.frag, for renders), the observed-frame conversion and the CPU reference.
//   r, g, b in [0, 1]; max = max(r,g,b), min = min(r,g,b), delta = max - min
//   hue  = 0 when delta == 0; else ((g-b)/delta mod 6, (b-r)/delta + 2, (r-g)/delta + 4 for max = r, g, b) / 6
//   sat  = delta / max (0 when max == 0)
//   int  = 0.299 r + 0.587 g + 0.114 b (luma)
//   8-bit: hue8 = floor(hue * 256 + 0.5) mod 256 (circular), sat8 = round(sat * 255), int8 = round(int * 255)
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "core/image.hpp"

namespace hvs {

/// (hue8, sat8, int8, 255) of an RGB colour with components in [0, 1], in float like the shader.
inline Rgba8 hsv8(float r, float g, float b) {
  const float mx = std::max(r, std::max(g, b)), mn = std::min(r, std::min(g, b)), d = mx - mn;
  float h = 0.0f;
  if (d > 0.0f) {
    if (mx == r) h = std::fmod((g - b) / d + 6.0f, 6.0f);
    else if (mx == g) h = (b - r) / d + 2.0f;
    else h = (r - g) / d + 4.0f;
    h /= 6.0f;
  }
  const float s = mx > 0.0f ? d / mx : 0.0f;
  const float i = 0.299f * r + 0.587f * g + 0.114f * b;
  Rgba8 out;
  out.r = static_cast<uint8_t>(static_cast<int>(std::floor(h * 256.0f + 0.5f)) & 255);
  out.g = static_cast<uint8_t>(std::lround(std::clamp(s, 0.0f, 1.0f) * 255.0f));
  out.b = static_cast<uint8_t>(std::lround(std::clamp(i, 0.0f, 1.0f) * 255.0f));
  out.a = 255;
  return out;
}

inline Rgba8 hsv8(Rgb8 c) { return hsv8(c.r / 255.0f, c.g / 255.0f, c.b / 255.0f); }

/// Circular hue distance of two 8-bit hues, normalised to [0, 1] (1 = opposite hues).
inline float hue_distance(uint8_t a, uint8_t b) {
  const int d = std::abs(static_cast<int>(a) - static_cast<int>(b));
  return static_cast<float>(std::min(d, 256 - d)) / 128.0f;
}

}  // namespace hvs
