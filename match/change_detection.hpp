#pragma once
// Segmentation by change detection between two depth images of the same viewpoint ("before" and "after" an
// object was added), with explicit rules for the pixels the range sensor could not measure.
//
// A pixel is *changed* (new surface) when, with b = before depth, a = after depth [m], 0 = not measured:
//   1. b > 0, a > 0:  b - a > threshold(b), threshold(z) = max(abs_threshold_m, rel_threshold_per_m * z^2)
//                     (the z^2 term follows the depth noise of triangulating sensors).
//   2. b = 0, a > 0:  nothing was measured before (a shadow or an out-of-range surface). New only when
//                     (a) at least `min_changed_neighbours` of its 8 neighbours are changed by rule 1, or
//                     (b) a is nearer than the nearest measured before-surface within `window_px` by more than
//                     threshold(that depth).
//                     With no measured before-pixel in the window and no changed neighbour it stays unchanged.
//   3. a = 0:         never new: the sensor sees nothing there now (its shadow, or a surface out of range).
//   4. a = 0, b = 0:  not new (a special case of 3).
// Verification asks the same of one frame (core/depth_holes.hpp): a hole is evidence against a hypothesis only
// where the sensor could have measured it, so the projector shadow and the edge dropout beside a depth step are
// hidden pixels, not missing ones.
// The changed mask is then opened (erosion + dilation, `opening_radius_px`) and split into 8-connected
// regions of at least `min_segment_px` pixels; their points are back-projected from the after image.
#include <vector>

#include "match/segment.hpp"

namespace hvs::match {

struct ChangeParams {
  float abs_threshold_m = 0.01f;       ///< smallest depth decrease that counts as a change [m]
  float rel_threshold_per_m = 0.003f;  ///< depth-dependent part: threshold grows as this * z^2 [1/m]
  int min_changed_neighbours = 3;      ///< rule 2a: changed 8-neighbours needed by an unmeasured-before pixel
  int window_px = 3;                   ///< rule 2b: half size of the window searched for the before-surface [px]
  int opening_radius_px = 1;           ///< opening with a (2 r + 1)^2 square; 0 = none [px]
  int min_segment_px = 50;             ///< smallest region kept as a segment [px]

  /// Names the first bad field: thresholds finite and > 0, min_changed_neighbours in 1..8, window and radius >= 0,
  /// min_segment_px >= 1.
  Status validate() const;
};

struct ChangeResult {
  Mask changed;                   ///< rules 1-4 before the opening
  Mask mask;                      ///< after the opening: the pixels that belong to segments or small regions
  std::vector<Segment> segments;  ///< regions of `mask` with >= min_segment_px pixels, largest first
};

/// Depth threshold [m] of rule 1 at depth z [m].
inline float change_threshold(const ChangeParams& p, float z) {
  const float rel = p.rel_threshold_per_m * z * z;
  return rel > p.abs_threshold_m ? rel : p.abs_threshold_m;
}

/// Errors: bad params or camera, before/after not sized like the camera, negative or non-finite depth.
Result<ChangeResult> detect_changes(const DepthImage& before, const DepthImage& after, const Camera& camera,
                                    const ChangeParams& params = {});

}  // namespace hvs::match
