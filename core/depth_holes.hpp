#pragma once
// Which unmeasured depth pixels the sensor could not have measured whatever stands there: the rule that makes a
// depth hole evidence against a hypothesis only where the sensor could have measured it (render/evidence.hpp
// counts these holes as hidden, not as missing). The change-detection rules for unmeasured pixels
// (match/change_detection.hpp) answer the same question for a before/after pair; this one needs one frame.
//
// A structured-light or time-of-flight sensor loses depth at a depth discontinuity: mixed pixels along the
// silhouette of a nearer surface (edge dropout), and, for a projector beside the camera along x, the strip of
// the farther surface that the nearer one shadows from the projector. Both leave runs of holes that lie between a
// near and a far surface. The rule, for each unmeasured pixel:
//   - along its row, the run of unmeasured pixels holding it is bounded on both sides by measured pixels whose
//     depths z_a, z_b differ by a discontinuity, |z_a - z_b| > jump(z) = max(min_jump_m, jump_per_m2 z^2) at
//     z = min(z_a, z_b), and the run is no longer than the projector shadow of that step,
//     f_x b (1/z_near - 1/z_far) pixels (b = projector_baseline_m), plus edge_run_px;   or
//   - along its column, the same with a run of at most edge_run_px (an edge dropout: no shadow along y).
// Such a hole is "explained". Holes on a face (random dropouts: both sides of the run on the same surface), runs
// longer than the shadow (an absorbing or specular surface), and runs touching the image border are not.
#include <cstdint>

#include "core/camera.hpp"
#include "core/image.hpp"
#include "core/result.hpp"

namespace hvs {

struct DepthHoleRules {
  bool enabled = true;                 ///< false: every hole counts (the seed system's rule)
  float min_jump_m = 0.02f;            ///< smallest depth step that is a discontinuity [m] ...
  float jump_per_m2 = 0.032f;          ///< ... growing as this * z^2 (twice the depth tolerance's) [1/m]
  double projector_baseline_m = 0.075; ///< projector-camera baseline along x: Kinect v1 / Xtion 7.5 cm [m]
  int edge_run_px = 3;                 ///< longest edge dropout [px] (and the slack on the shadow's width)
  Status validate() const;             ///< the message names the field
};

/// 1 where the pixel has no depth and the rules explain the hole, else 0. Errors: bad rules, a depth image whose
/// size is not the camera's.
Result<Image<uint8_t>> explained_holes(const DepthImage& depth, const Camera& camera, const DepthHoleRules& rules = {});

}  // namespace hvs
