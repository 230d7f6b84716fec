#include "render/renderer.hpp"

#include <algorithm>
#include <cmath>

namespace hvs {

Status RenderParams::validate() const {
  if (!(near_m > 0) || !(far_m > near_m) || !std::isfinite(far_m))
    return Error{"RenderParams: need 0 < near_m < far_m < inf (got near " + std::to_string(near_m) + ", far " +
                 std::to_string(far_m) + ")"};
  if (tile_padding_px < 0 || tile_padding_px > 256) return Error{"RenderParams: tile_padding_px must be in [0, 256]"};
  if (!(ambient >= 0 && ambient <= 1)) return Error{"RenderParams: ambient must be in [0, 1]"};
  if (!(max_error_px > 0)) return Error{"RenderParams: max_error_px must be > 0"};
  if (!(rotation_tolerance > 0 && rotation_tolerance < 0.5))
    return Error{"RenderParams: rotation_tolerance must be in (0, 0.5)"};
  return {};
}

std::optional<Rect> hypothesis_roi(const Camera& camera, const RenderModelLibrary& library, const Hypothesis& h,
                                   const RenderParams& params) {
  const RenderModel* m = library.find(h.model_id);
  return m ? hypothesis_roi(camera, *m, h.T_cam_model, params) : std::nullopt;
}

std::optional<Rect> hypothesis_roi(const Camera& camera, const RenderModel& model, const Pose& T_cam_model,
                                   const RenderParams& params) {
  double umin = 1e30, umax = -1e30, vmin = 1e30, vmax = -1e30;
  bool behind = false, any_front = false;
  // Slightly inflated box so that discs and rounding never fall outside the tile.
  OrientedBox box = model.obb;
  box.half_extents = box.half_extents.array() + 1e-4;
  for (const Eigen::Vector3d& c : box.corners()) {
    const Eigen::Vector3d p = T_cam_model * c;
    if (p.z() <= params.near_m) {
      behind = true;
      continue;
    }
    if (p.z() < params.far_m) any_front = true;
    const double u = camera.fx * p.x() / p.z() + camera.cx;
    const double v = camera.fy * p.y() / p.z() + camera.cy;
    umin = std::min(umin, u), umax = std::max(umax, u), vmin = std::min(vmin, v), vmax = std::max(vmax, v);
  }
  if (behind) {
    // The box crosses the near plane: fall back to the whole frame (clipping does the rest).
    const double zc = (T_cam_model * model.obb.center).z();
    if (zc + model.bounding_radius <= params.near_m) return std::nullopt;
    return Rect{0, 0, camera.width, camera.height};
  }
  if (!any_front) return std::nullopt;
  const int pad = params.tile_padding_px;
  const int u0 = std::max(0, static_cast<int>(std::floor(umin)) - pad);
  const int v0 = std::max(0, static_cast<int>(std::floor(vmin)) - pad);
  const int u1 = std::min(camera.width, static_cast<int>(std::ceil(umax)) + 1 + pad);
  const int v1 = std::min(camera.height, static_cast<int>(std::ceil(vmax)) + 1 + pad);
  if (u1 <= u0 || v1 <= v0) return std::nullopt;
  return Rect{u0, v0, u1 - u0, v1 - v0};
}

}  // namespace hvs
