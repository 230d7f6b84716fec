#pragma once
// Known-world segmentation: what the sensor sees in front of (or away from) a known model of the environment
// is new. (a) A camera frame against the world rendered at the camera pose; (b) a laser scan in world
// coordinates against the world mesh, compared only with the triangles within the sensor's reach.
#include <Eigen/Core>
#include <vector>

#include "match/segment.hpp"
#include "match/world_index.hpp"

namespace hvs::match {

// ---- (a) camera frame -----------------------------------------------------------------------------------------

struct WorldDepthParams {
  float abs_threshold_m = 0.02f;       ///< observed must be nearer than the world by more than this [m] ...
  float rel_threshold_per_m = 0.003f;  ///< ... or by rel * z_world^2 when larger [1/m]
  int opening_radius_px = 1;           ///< opening of the new-pixel mask; 0 = none [px]
  int min_segment_px = 50;             ///< smallest region kept as a segment [px]

  Status validate() const;
};

struct WorldDepthResult {
  Mask is_new;                    ///< per pixel, before the opening
  Mask mask;                      ///< after the opening
  std::vector<Segment> segments;  ///< regions of `mask`, largest first; points from `observed`
};

/// A pixel is new when observed z_o > 0 and either the world has no surface there (rendered z_w = 0) or
/// z_w - z_o > max(abs_threshold_m, rel_threshold_per_m * z_w^2). Unmeasured pixels (z_o = 0) are never new.
/// `world` is the known world rendered (linear depth [m]) with `camera` at the frame's pose.
/// Errors: bad params or camera, images not sized like the camera, negative or non-finite depth.
Result<WorldDepthResult> segment_against_world(const DepthImage& observed, const DepthImage& world,
                                               const Camera& camera, const WorldDepthParams& params = {});

// ---- (b) laser scan -------------------------------------------------------------------------------------------

struct ScanParams {
  double distance_threshold_m = 0.05;  ///< a point farther than this from every reachable surface is new [m]
  double max_range_m = 30.0;           ///< sensor reach: radius of the valid segment around the sensor [m]
  bool exact_distance = false;         ///< true: `distance` is the exact nearest distance (when <= threshold);
                                       ///< false: the search stops at the first surface within the threshold

  Status validate() const;
};

struct ScanResult {
  std::vector<uint8_t> is_new;   ///< per point: 1 = farther than the threshold from the valid segment
  std::vector<float> distance;   ///< per point [m]: see ScanParams::exact_distance; +inf when none within
                                 ///< the threshold, NaN for points beyond max_range_m (never new)
  std::vector<int> new_points;   ///< indices of the new points, ascending
  size_t valid_triangles = 0;    ///< size of the valid segment
  size_t out_of_range = 0;       ///< points farther than max_range_m from the sensor
};

/// Compares each scan point (world frame [m]) with the triangles of `world` that intersect the ball of
/// max_range_m around `sensor_position` (world frame). Errors: bad params, empty scan, non-finite point.
Result<ScanResult> segment_scan(const WorldIndex& world, const std::vector<Eigen::Vector3f>& scan,
                                const Eigen::Vector3d& sensor_position, const ScanParams& params = {});

}  // namespace hvs::match
