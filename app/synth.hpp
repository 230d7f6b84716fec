#pragma once
// A synthetic RGB-D frame of known objects on a table, as a Kinect-like sensor would see it: the objects
// rendered at their poses over an analytic table top (world z = 0), lit by a point light with cast shadows,
// and the depth degraded like a structured-light sensor's (noise growing with z^2, millimetre steps, holes
// in the projector's shadow, at depth edges, at grazing angles and at random). Deterministic for a seed.
#include <cstdint>
#include <optional>
#include <vector>

#include "core/frame.hpp"
#include "core/hypothesis.hpp"
#include "render/renderer.hpp"

namespace hvs::app {

/// The table top: the rectangle [x0, x1] x [y0, y1] of the world plane z = 0, with a procedural wood texture.
struct TableParams {
  double x0 = -0.60, x1 = 0.60;  ///< extent along world x [m]
  double y0 = -0.35, y1 = 0.80;  ///< extent along world y [m]
  Rgb8 wood{182, 140, 98};       ///< mean sRGB colour of the wood
};

struct SensorParams {
  // Depth (Kinect v1-like).
  double depth_sigma_m = 0.0015;       ///< depth noise sigma at 0.5 m [m]; grows with (z / 0.5 m)^2
  double depth_step_m = 0.001;         ///< quantisation step [m]
  double projector_baseline_m = 0.075; ///< projector offset along camera +x [m]: its shadow has no depth
  double edge_jump_m = 0.015;          ///< a neighbour farther or nearer by more marks a depth edge [m]
  double edge_dropout = 0.6;           ///< probability that an edge pixel has no depth
  double grazing_deg = 78.0;           ///< surfaces seen at more than this angle from their normal: no depth [deg]
  int holes = 8;                       ///< random elliptic holes (specular spots, dark stains)
  double dropout = 0.002;              ///< fraction of isolated random pixels without depth
  // Colour.
  double light_ambient = 0.35;         ///< ambient part of the shading
  double color_sigma = 1.5;            ///< colour noise sigma [8-bit levels]
  double blur_sigma_px = 0.6;          ///< optical blur [px]
  double vignetting = 0.12;            ///< brightness loss in the image corners (fraction)
  uint32_t seed = 1;                   ///< random seed
};

/// Renders the frame seen by `camera` of the objects `objects` (models known to `renderer`, which must draw
/// unshaded albedo: RenderParams::ambient = 1). `T_cam_world` places the table and the light; without it the
/// frame has no table and no cast shadows, and the light sits at the camera. `light_world` is the point light's
/// position in the world frame [m]. `table` is drawn only with `T_cam_world`.
Result<Frame> synthesize_frame(Renderer& renderer, const Camera& camera, const std::vector<Hypothesis>& objects,
                               const std::optional<Pose>& T_cam_world, const std::optional<TableParams>& table,
                               const Eigen::Vector3d& light_world, const SensorParams& params = {});

}  // namespace hvs::app
