#include "match/world_segmentation.hpp"

#include <cmath>
#include <limits>
#include <sstream>

namespace hvs::match {

Status WorldDepthParams::validate() const {
  if (Status s = detail::require_positive("world segmentation: abs_threshold_m", abs_threshold_m); !s) return s;
  if (Status s = detail::require_positive("world segmentation: rel_threshold_per_m", rel_threshold_per_m); !s)
    return s;
  if (opening_radius_px < 0)
    return Error{"world segmentation: opening_radius_px must be >= 0 (got " + std::to_string(opening_radius_px) + ")"};
  if (min_segment_px < 1)
    return Error{"world segmentation: min_segment_px must be >= 1 (got " + std::to_string(min_segment_px) + ")"};
  return Status::Ok();
}

Result<WorldDepthResult> segment_against_world(const DepthImage& observed, const DepthImage& world,
                                               const Camera& camera, const WorldDepthParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  if (Status s = detail::check_depth("world segmentation: observed", observed, camera); !s) return s.error();
  if (Status s = detail::check_depth("world segmentation: world", world, camera); !s) return s.error();
  WorldDepthResult r;
  r.is_new = Mask(camera.width, camera.height);
  for (size_t i = 0; i < observed.data.size(); ++i) {
    const float zo = observed.data[i], zw = world.data[i];
    if (zo <= 0) continue;
    const float th = std::max(p.abs_threshold_m, p.rel_threshold_per_m * zw * zw);
    r.is_new.data[i] = zw <= 0 || zw - zo > th;
  }
  r.mask = open_mask(r.is_new, p.opening_radius_px);
  auto segs = segments_from_mask(r.mask, observed, camera, p.min_segment_px);
  if (!segs) return segs.error();
  r.segments = std::move(segs).value();
  return r;
}

Status ScanParams::validate() const {
  if (Status s = detail::require_positive("scan segmentation: distance_threshold_m", distance_threshold_m); !s)
    return s;
  if (Status s = detail::require_positive("scan segmentation: max_range_m", max_range_m); !s) return s;
  return Status::Ok();
}

Result<ScanResult> segment_scan(const WorldIndex& world, const std::vector<Eigen::Vector3f>& scan,
                                const Eigen::Vector3d& sensor, const ScanParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  if (scan.empty()) return Error{"scan segmentation: the scan has no points"};
  if (!sensor.allFinite()) return Error{"scan segmentation: the sensor position is not finite"};
  for (size_t i = 0; i < scan.size(); ++i)
    if (!scan[i].allFinite()) {
      std::ostringstream os;
      os << "scan segmentation: point " << i << " is not finite (" << scan[i].transpose() << ")";
      return Error{os.str()};
    }
  ScanResult r;
  // The valid segment: only the triangles the sensor can reach take part.
  std::vector<uint8_t> valid;
  world.triangles_in_ball(sensor, p.max_range_m, valid);
  for (uint8_t v : valid) r.valid_triangles += v;

  r.is_new.assign(scan.size(), 0);
  r.distance.assign(scan.size(), std::numeric_limits<float>::quiet_NaN());
  std::vector<uint32_t> stamp;
  uint32_t stamp_id = 0;
  const double range2 = p.max_range_m * p.max_range_m;
  for (size_t i = 0; i < scan.size(); ++i) {
    const Eigen::Vector3d q = scan[i].cast<double>();
    if ((q - sensor).squaredNorm() > range2) {
      ++r.out_of_range;
      continue;
    }
    const double d = world.distance_within(q, p.distance_threshold_m, valid, !p.exact_distance, stamp, stamp_id);
    r.distance[i] = static_cast<float>(d);
    if (d > p.distance_threshold_m) {
      r.is_new[i] = 1;
      r.new_points.push_back(static_cast<int>(i));
    }
  }
  return r;
}

}  // namespace hvs::match
