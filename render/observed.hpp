#pragma once
// The observed frame prepared once for scoring: depth [m] and (hue, saturation, intensity, valid) per pixel.
#include <map>

#include "core/depth_holes.hpp"
#include "core/frame.hpp"
#include "core/image.hpp"

namespace hvs {

struct ObservedFrame {
  Camera camera;      ///< of the sampled grid: the frame's camera with fx, fy, cx, cy, size divided by `stride`
  int stride = 1;     ///< pixel (u, v) here is frame pixel (stride u, stride v)
  DepthImage depth;   ///< metres, 0 = not measured, kExplainedHoleDepth = not measurable (an explained hole)
  Image<Rgba8> hsv;   ///< hsv8() of the colour image; alpha 255 where colour exists, all 0 for range-only frames
  bool has_color = false;
};

/// Validates the frame (Frame::validate) and converts its colour once. With `stride` s > 1 only every s-th
/// pixel in u and v is kept (s^2 fewer pixels to render and compare): sampled pixel (u, v) is frame pixel
/// (s u, s v) exactly, because the camera becomes (fx/s, fy/s, cx/s, cy/s) with ceil(W/s) x ceil(H/s) pixels.
/// Depth holes that `holes` explains (core/depth_holes.hpp, judged on the full frame) get depth -1 here: every
/// comparison then finds the observed surface "nearer" than any hypothesis, so they count as hidden (occluded:
/// no evidence either way) instead of as missing, on the CPU and on the GPU alike; holes it does not explain stay 0.
Result<ObservedFrame> prepare_observed(const Frame& frame, int stride = 1, const DepthHoleRules& holes = {});

/// One frame sampled to each pixel stride asked for, each prepared (prepare_observed) by the first request for it:
/// for callers that score the same frame again and again (recognize's explaining-away rounds, the cascade's
/// levels). Only for one frame, unchanged, and one set of hole rules: a request for another Frame object is an
/// error, as the grids would be another frame's.
class ObservedGrids {
 public:
  Result<const ObservedFrame*> get(const Frame& frame, int stride, const DepthHoleRules& holes);
  size_t prepared() const { return grids_.size(); }  ///< grids prepared so far

 private:
  const Frame* frame_ = nullptr;
  std::map<int, ObservedFrame> grids_;  // stride -> the frame sampled to it
};

/// The depth an explained hole has in ObservedFrame::depth.
inline constexpr float kExplainedHoleDepth = -1.0f;

inline constexpr int kMaxPixelStride = 8;  ///< largest accepted stride

}  // namespace hvs
