#pragma once
// The observed frame prepared once for scoring: depth [m] and (hue, saturation, intensity, valid) per pixel.
#include "core/frame.hpp"
#include "core/image.hpp"

namespace hvs {

struct ObservedFrame {
  Camera camera;
  DepthImage depth;   ///< metres, 0 = not measured
  Image<Rgba8> hsv;   ///< hsv8() of the colour image; alpha 255 where colour exists, all 0 for range-only frames
  bool has_color = false;
};

/// Validates the frame (Frame::validate) and converts its colour once.
Result<ObservedFrame> prepare_observed(const Frame& frame);

}  // namespace hvs
