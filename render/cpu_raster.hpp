#pragma once
// Triangle rasterizer of the CPU reference renderer: the rules the Vulkan raster shaders implement.
//
// Conventions (the definition the GPU renderer is tested against):
// - Vertices: p_cam = R p + t in double (RenderVertex floats widened); triangles clipped in camera space against
//   Z = near (new vertices interpolated from the inside vertex to the outside one); fragments with Z > far dropped.
// - Projection: x = fx X/Z + cx, y = fy Y/Z + cy (OpenCV pixels), snapped to 1/256 px (Vulkan's
//   subPixelPrecisionBits = 8). Pixel (u, v) is sampled at its centre, exactly (u, v) in these coordinates.
// - Coverage: edge functions in double, each edge evaluated from its lexicographically smaller vertex so that two
//   triangles sharing an edge get exactly opposite values; top-left fill rule with y down (a sample on an edge is
//   covered only by a top edge (horizontal, interior below) or a left edge (going up)). No back-face culling.
// - Attributes perspective-correct: barycentrics / Z interpolated linearly in the screen, depth = 1 / interp(1/Z).
// - Fragment: disc cut (d.d > 1 discarded), z-test strict less (0 = empty), shade = ambient + (1 - ambient)
//   |n_cam . w| with w = -normalize(p_cam), rgb = round(clamp(albedo shade, 0, 1) 255), alpha 255; the optional
//   hsv target gets hsv8() (render/hsv.hpp) of the clamped float colour, converted to float before the 8-bit rounding.
#include <Eigen/Core>
#include <climits>
#include <cstdint>
#include <vector>

#include "core/camera.hpp"
#include "core/image.hpp"
#include "core/pose.hpp"
#include "render/render_model.hpp"

namespace hvs::raster {

/// Sub-pixel grid of projected vertices [steps per px].
inline constexpr double kSubpixelSteps = 256.0;

/// One hypothesis ready to draw: a level of a model and its vertices in the camera frame.
struct DrawItem {
  const RenderModel* model = nullptr;
  const RenderLevel* level = nullptr;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< rotation of T_cam_model, for the normals
  std::vector<Eigen::Vector3d> p_cam;               ///< level vertices in the camera frame [m]
  int32_t instance_id = 0;                          ///< written to Target::instance
};

/// Transforms the vertices of `model.levels[level]` by T_cam_model.
DrawItem make_draw_item(const RenderModel& model, int level, const Pose& T_cam_model, int32_t instance_id = 0);

struct RasterParams {
  double near_m = 0.01;  ///< near clip plane [m]
  double far_m = 50.0;   ///< far plane [m]: fragments beyond are dropped
  float ambient = 0.3f;  ///< ambient part of the headlight shading
};

/// Where fragments go: a window of the frame whose pixel (0, 0) is frame pixel (u0, v0). All images have the
/// window's size; only window rows [row_begin, row_end) are written (bands for parallel full-frame rendering).
struct Target {
  int u0 = 0, v0 = 0;
  DepthImage* depth = nullptr;         ///< linear Z [m], 0 = empty; read for the z-test
  Image<Rgba8>* color = nullptr;       ///< shaded colour, alpha 255 = covered
  Image<int32_t>* instance = nullptr;  ///< optional: DrawItem::instance_id of the visible fragment
  int row_begin = 0, row_end = INT_MAX;
  Image<Rgba8>* hsv = nullptr;         ///< optional: (hue8, sat8, int8, 255) of the shaded colour, see hsv.hpp
};

/// Draws the triangles of `item` in index order into `target` (camera: the whole frame's intrinsics).
void draw(const DrawItem& item, const Camera& camera, const RasterParams& params, Target& target);

}  // namespace hvs::raster
