#pragma once
// Per-hypothesis evidence: how a hypothesis's rendered tile agrees with the observed frame, as compact
// counters (DESIGN.md; warehouse-picking system's f_D and f_C, VR-robotics system's correlation sites).
// Computed on the GPU by render/gpu_scorer and by the plain C++ reference here, which the tests compare:
// integer counts equal, sums within 1e-4 relative.
//
// The depth tolerance th grows with the square of the depth, like the error of structured-light sensors
// (Kinect v1, Xtion): th(z) = max(depth_inlier_m, depth_inlier_per_m2 * z * z), in float exactly as
// depth_tolerance() below writes it ((k * z) * z, then max; no fused multiply-add), z = D_hyp for pixels and
// z = Z for sites. A constant tolerance is depth_inlier_per_m2 = 0.
//
// For each covered pixel i of the tile, with D_hyp the rendered depth and D_obs the observed one:
//   D_obs == 0                    -> no_depth (a hole the sensor could have filled)
//   (a hole it could not have filled, core/depth_holes.hpp, has D_obs = -1 and so is "occluded" below)
//   |D_obs - D_hyp| <  th         -> inlier (f_D = 1)
//   D_obs < D_hyp - th            -> occluded: something real is in front (not evidence against)
//   D_obs > D_hyp + th            -> conflict: the hypothesis would hide a surface that is visibly there
// exactly, in float: d = D_obs - D_hyp; inlier when |d| < th(D_hyp), else occluded when d < 0, else conflict
// (covered = tile colour alpha != 0, the same pixels as hsv alpha != 0),
// and for inliers the colour cue f_C:
//   both saturations >= min_saturation -> f_C = 1 - d_hue (circular hue distance in [0,1]), counted in hue_px
//     (compared in 8 bits: sat8 >= min_saturation8(min_saturation) = ceil(255 min_saturation)), and counted in
//     hue_agree_px as well when the 8-bit distance min(d, 256 - d) <= hue_agreement8(hue_agreement_deg)
//   otherwise                          -> f_C = 1 - |I_obs - I_hyp| (intensity in [0,1]), counted in gray_px
//   model without colour or frame without colour -> f_C = 1 (judged on depth alone)
//   score_sum = sum over pixels of f_D * f_C.
// All colour sums are exact: hue terms are integers / 128 (f_C = (128 - min(d, 256 - d)) / 128 for 8-bit hue
// difference d) and intensity terms integers / 255, so GPU and CPU agree exactly, whatever the summation order.
// Sites (only for photometric hypotheses; evidence.sites is empty otherwise), in this order of tests: projection p
// of the site; u, v = round(fx X/Z + cx, fy Y/Z + cy) with round(x) = floor(x + 0.5), computed in double.
//   Z <= 0 or (u,v) outside the frame               -> OutsideFrame
//   no covered pixel in the 3x3 around (u,v) with |D_hyp - Z| < site_depth_m -> SelfOccluded
//   D_obs(u,v) == 0 -> NoDepth;  D_obs(u,v) < Z - th(Z) (float, Z = float(site depth)) -> Occluded
//   window (ncc_window^2, clipped to the frame): a = rendered intensity8 (0 where not covered), b = observed
//   intensity8; integer box sums Sa, Sb, Saa, Sbb, Sab over the n window pixels;
//   var_a = n Saa - Sa^2, var_b = n Sbb - Sb^2 (exact integers); either < n^2 (std < 1 grey level) -> Flat;
//   ncc = (n Sab - Sa Sb) / sqrt(var_a var_b).
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/camera.hpp"
#include "core/model.hpp"
#include "core/pose.hpp"
#include "render/observed.hpp"
#include "render/renderer.hpp"

namespace hvs {

struct EvidenceParams {
  static constexpr int kMaxNccWindow = 31;  ///< largest accepted ncc_window [px]
  static constexpr int kMaxSites = 64;      ///< largest accepted max_sites

  // Depth tolerance th(z) = max(depth_inlier_m, depth_inlier_per_m2 z^2): 15 mm at the LM-O can's 0.97 m (BOP's
  // visibility tolerance, and the smallest that accepts its GT: Kinect v1 misses the thin handle, conflicts 0.16),
  // 4.7-12 mm for the YCB-V objects at 0.54-0.86 m, where a constant 10-15 mm accepts 30-degree turns of the
  // foam brick and the 3-cm shift of the sugar box (test_verify_real; numbers in verify/verdict.hpp).
  float depth_inlier_m = 0.005f;       ///< th floor: the tolerance at close range [m]
  float depth_inlier_per_m2 = 0.016f;  ///< th = this * z^2 beyond the floor [1/m]: 16 mm at 1 m
  float min_saturation = 0.15f;   ///< below this (observed or rendered) hue is not used [0..1]
  /// A hue pixel agrees when its circular hue distance is at most this [degrees] (hue_agree_px). 15: half the
  /// 30-degree step from red to orange, so that a red model on an orange surface agrees nowhere; the sensor's hue
  /// noise on saturated colours is a few degrees. Compared in 8 bits (hue_agreement8). In (0, 90].
  float hue_agreement_deg = 15.0f;
  int ncc_window = 15;            ///< correlation-site window side [px], odd
  float site_depth_m = 0.010f;    ///< a site is self-occluded when the rendered depth at it is nearer by more [m]
  int max_sites = 16;             ///< sites per model taken into account
  /// Which depth holes the sensor could not have measured (core/depth_holes.hpp): those count as hidden, not as
  /// missing (render/observed.hpp).
  DepthHoleRules holes;

  Status validate() const;  ///< checks ranges; the message names the field
};

/// Side of the NCC window in samples on a grid of pixel stride s: ncc_window / s rounded down to an odd number,
/// at least 3, so that the window keeps about the same footprint in the frame (15 px: 15, 7, 5, 3 at s = 1..4).
inline int ncc_window_samples(const EvidenceParams& p, int stride) {
  int w = p.ncc_window / (stride < 1 ? 1 : stride);
  if (w % 2 == 0) --w;
  return w < 3 ? 3 : w;
}

/// th(z) of the definition above, in the exact float order the GPU uses.
inline float depth_tolerance(const EvidenceParams& p, float z) {
  const float quadratic = (p.depth_inlier_per_m2 * z) * z;
  return quadratic > p.depth_inlier_m ? quadratic : p.depth_inlier_m;
}

enum class SiteVisibility : uint8_t {
  Visible = 0,
  OutsideFrame,   ///< projection (or the point itself) outside the frame / behind the camera
  SelfOccluded,   ///< the model's own surface hides it at this pose
  Occluded,       ///< observed surface in front of it (another object)
  NoDepth,        ///< no observed depth at the site
  Flat,           ///< a window without contrast: NCC undefined
};

struct SiteEvidence {
  int site = -1;                               ///< index into the model's sites
  SiteVisibility visibility = SiteVisibility::OutsideFrame;
  float ncc = 0;                               ///< [-1, 1], only meaningful when visible
  int u = 0, v = 0;                            ///< window centre in the frame [px]
  bool visible() const { return visibility == SiteVisibility::Visible; }
};

struct HypothesisEvidence {
  uint32_t rendered_px = 0;  ///< covered pixels of the tile: the model's expected visible area at this pose
  uint32_t no_depth_px = 0;  ///< covered, no observed depth
  uint32_t inlier_px = 0;    ///< f_D = 1
  uint32_t occluded_px = 0;  ///< observed surface nearer by more than th
  uint32_t conflict_px = 0;  ///< observed surface farther by more than th
  uint32_t hue_px = 0;       ///< inliers compared by hue
  uint32_t gray_px = 0;      ///< inliers compared by intensity (low saturation)
  uint32_t hue_agree_px = 0; ///< hue_px whose hue distance is at most EvidenceParams::hue_agreement_deg
  double hue_sum = 0;        ///< sum of f_C over hue_px
  double gray_sum = 0;       ///< sum of f_C over gray_px
  double score_sum = 0;      ///< sum of f_D * f_C (source score)
  bool photometric = true;   ///< false: model or frame without colour, f_C = 1
  std::vector<SiteEvidence> sites;

  uint32_t visible_px() const { return rendered_px - occluded_px; }   ///< not hidden by something real
  uint32_t measured_px() const { return inlier_px + conflict_px; }    ///< visible with observed depth
  double score_per_visible() const { return visible_px() ? score_sum / visible_px() : 0.0; }
  double score_per_area() const { return rendered_px ? score_sum / rendered_px : 0.0; }
};

/// The saturation test in 8 bits: sat8 >= min_saturation8(p) exactly when sat8 / 255 >= p.
inline uint32_t min_saturation8(float min_saturation) {
  return static_cast<uint32_t>(std::ceil(static_cast<double>(min_saturation) * 255.0 - 1e-6));
}

/// The agreement distance in 8-bit hue steps: floor(deg * 256 / 360), at least 0 (15 degrees: 10 steps, 14.06 deg).
inline uint32_t hue_agreement8(float deg) {
  const double steps = std::floor(static_cast<double>(deg) * 256.0 / 360.0 + 1e-6);
  return steps > 0 ? static_cast<uint32_t>(steps) : 0u;
}

/// The fraction of hue pixels that agree when the colours are unrelated (hue differences uniform over the
/// circle): (2 a + 1) / 256 of the 8-bit differences lie within a = hue_agreement8(deg) steps.
inline double hue_chance_agreement(float deg) { return (2.0 * hue_agreement8(deg) + 1.0) / 256.0; }

/// Projection of a site at a pose: window centre (rounded pixel), depth, and whether it is in front.
struct SiteProjection {
  int u = 0, v = 0;
  float z = 0;          ///< camera-frame depth of the site [m]
  bool in_front = false;
};
SiteProjection project_site(const Camera& camera, const Pose& T_cam_model, const CorrelationSite& site);

/// CPU reference: the evidence of one hypothesis from its rendered tile. `sites` are the model's sites
/// (at most params.max_sites are used); `photometric` false means f_C = 1.
HypothesisEvidence score_tile(const ObservedFrame& observed, const TileRender& tile, const Pose& T_cam_model,
                              const std::vector<CorrelationSite>& sites, bool photometric,
                              const EvidenceParams& params);

}  // namespace hvs
