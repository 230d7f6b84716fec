#pragma once
// Segments: connected regions of a pixel mask with their 3D points, and the mask operations behind them.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "core/camera.hpp"
#include "core/image.hpp"
#include "core/result.hpp"

namespace hvs::match {

using Mask = Image<uint8_t>;  ///< 1 = set, 0 = clear; row-major like every image

/// One connected region of a mask.
struct Segment {
  std::vector<int> pixels;               ///< row-major pixel indices v * width + u, ascending
  Rect rect;                             ///< bounding rectangle of `pixels`
  std::vector<Eigen::Vector3f> points;   ///< camera frame [m], one per pixel of nonzero depth, in `pixels` order
};

/// Back-projects pixel (u, v) at depth z [m] through the pinhole camera (DESIGN.md conventions).
inline Eigen::Vector3f backproject(const Camera& c, int u, int v, float z) {
  return {static_cast<float>((u - c.cx) / c.fx * z), static_cast<float>((v - c.cy) / c.fy * z), z};
}

/// Morphological opening with a (2 r + 1)^2 square: erosion then dilation; r = 0 returns the mask unchanged.
/// Pixels outside the image count as clear for the erosion. The result is a subset of the input.
Mask open_mask(const Mask& mask, int radius_px);

/// 8-connected regions of `mask` with at least `min_pixels` pixels, largest first; points from `depth`
/// (pixels of depth 0 get no point). Errors: sizes of mask, depth and camera differ, min_pixels < 1.
Result<std::vector<Segment>> segments_from_mask(const Mask& mask, const DepthImage& depth, const Camera& camera,
                                                int min_pixels);

/// Every measured pixel of `depth` as a camera-frame point [m], with its row-major pixel index.
struct FramePoints {
  std::vector<Eigen::Vector3f> points;
  std::vector<int> pixels;
};
/// Points of every `stride`-th pixel in u and v (stride >= 1). Errors: size mismatch, bad camera, stride < 1.
Result<FramePoints> frame_points(const DepthImage& depth, const Camera& camera, int stride = 1);

namespace detail {
/// "name must be finite and > 0 (got v)" when v is not; used by every validate() of match/.
Status require_positive(const char* what, double v);
/// Camera valid and depth sized like it.
Status check_depth(const char* what, const DepthImage& depth, const Camera& camera);
}  // namespace detail

}  // namespace hvs::match
