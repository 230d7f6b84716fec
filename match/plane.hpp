#pragma once
// The points that stand on a support plane (the plane and its fit: core/plane.hpp).
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <vector>

#include "core/plane.hpp"
#include "match/segment.hpp"

namespace hvs::match {

struct AboveParams {
  double min_height_m = 0.01;  ///< keep points at least this far above the plane [m] ...
  double max_height_m = std::numeric_limits<double>::infinity();  ///< ... and at most this far [m]

  Status validate() const;
};

/// Indices (ascending) of the points whose signed distance to `plane` lies in [min_height_m, max_height_m].
/// Errors: bad params, NaN point.
Result<std::vector<int>> segment_above_plane(const std::vector<Eigen::Vector3f>& points, const Plane& plane,
                                             const AboveParams& params = {});

/// The same for the measured pixels of a depth image (camera frame): their points and pixel indices.
Result<FramePoints> segment_above_plane(const DepthImage& depth, const Camera& camera, const Plane& plane,
                                        const AboveParams& params = {});

}  // namespace hvs::match
