#include "core/depth_holes.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace hvs {

Status DepthHoleRules::validate() const {
  auto bad = [](const std::string& m) { return Status(Error{"DepthHoleRules: " + m, ErrorCode::InvalidArgument}); };
  if (!(std::isfinite(min_jump_m) && min_jump_m > 0)) return bad("min_jump_m must be finite and > 0");
  if (!(std::isfinite(jump_per_m2) && jump_per_m2 >= 0)) return bad("jump_per_m2 must be finite and >= 0");
  if (!(std::isfinite(projector_baseline_m) && projector_baseline_m >= 0))
    return bad("projector_baseline_m must be finite and >= 0");
  if (edge_run_px < 0 || edge_run_px > 64) return bad("edge_run_px must be in [0, 64]");
  return {};
}

namespace {

/// Marks the explained holes of one line of pixels (a row or a column): `at(i)` its depth, `mark(i)` its flag.
template <class At, class Mark>
void scan_line(int n, const At& at, const Mark& mark, const DepthHoleRules& r, double f, bool shadow) {
  int i = 0;
  while (i < n) {
    if (at(i) > 0) {
      ++i;
      continue;
    }
    const int first = i;
    while (i < n && !(at(i) > 0)) ++i;
    const int last = i - 1;  // the run [first, last]
    if (first == 0 || i == n) continue;  // touches the border: nothing to tell
    const float za = at(first - 1), zb = at(i);
    const float z_near = std::min(za, zb), z_far = std::max(za, zb);
    const float jump = std::max(r.min_jump_m, (r.jump_per_m2 * z_near) * z_near);
    if (!(z_far - z_near > jump)) continue;  // both sides on one surface: a hole on a face
    double allowed = r.edge_run_px;
    if (shadow) allowed += f * r.projector_baseline_m * (1.0 / z_near - 1.0 / z_far);
    if (last - first + 1 > allowed) continue;
    for (int k = first; k <= last; ++k) mark(k);
  }
}

}  // namespace

Result<Image<uint8_t>> explained_holes(const DepthImage& depth, const Camera& camera, const DepthHoleRules& rules) {
  if (Status s = rules.validate(); !s) return s.error();
  const int W = depth.width, H = depth.height;
  if (W != camera.width || H != camera.height)
    return Error{"explained_holes: the depth image is " + std::to_string(W) + "x" + std::to_string(H) +
                     " but the camera is " + std::to_string(camera.width) + "x" + std::to_string(camera.height),
                 ErrorCode::InvalidArgument};
  Image<uint8_t> out(W, H, 0);
  if (!rules.enabled) return out;
  for (int v = 0; v < H; ++v)
    scan_line(W, [&](int u) { return depth.at(u, v); }, [&](int u) { out.at(u, v) = 1; }, rules, camera.fx, true);
  for (int u = 0; u < W; ++u)
    scan_line(H, [&](int v) { return depth.at(u, v); }, [&](int v) { out.at(u, v) = 1; }, rules, camera.fy, false);
  return out;
}

}  // namespace hvs
