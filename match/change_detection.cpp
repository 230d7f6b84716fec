#include "match/change_detection.hpp"

#include <algorithm>
#include <limits>

namespace hvs::match {

Status ChangeParams::validate() const {
  if (Status s = detail::require_positive("change detection: abs_threshold_m", abs_threshold_m); !s) return s;
  if (Status s = detail::require_positive("change detection: rel_threshold_per_m", rel_threshold_per_m); !s)
    return s;
  if (min_changed_neighbours < 1 || min_changed_neighbours > 8)
    return Error{"change detection: min_changed_neighbours must be in 1..8 (got " +
                 std::to_string(min_changed_neighbours) + ")"};
  if (window_px < 0) return Error{"change detection: window_px must be >= 0 (got " + std::to_string(window_px) + ")"};
  if (opening_radius_px < 0)
    return Error{"change detection: opening_radius_px must be >= 0 (got " + std::to_string(opening_radius_px) + ")"};
  if (min_segment_px < 1)
    return Error{"change detection: min_segment_px must be >= 1 (got " + std::to_string(min_segment_px) + ")"};
  return Status::Ok();
}

Result<ChangeResult> detect_changes(const DepthImage& before, const DepthImage& after, const Camera& camera,
                                    const ChangeParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  if (Status s = detail::check_depth("change detection: before", before, camera); !s) return s.error();
  if (Status s = detail::check_depth("change detection: after", after, camera); !s) return s.error();
  const int w = camera.width, h = camera.height;
  ChangeResult r;
  r.changed = Mask(w, h);

  // Rule 1: both measured.
  Mask both(w, h);
  for (size_t i = 0; i < before.data.size(); ++i) {
    const float b = before.data[i], a = after.data[i];
    if (b > 0 && a > 0 && b - a > change_threshold(p, b)) both.data[i] = 1;
  }
  r.changed = both;

  // Rule 2: unmeasured before, measured after. Rules 3 and 4 leave the pixel unchanged.
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const float b = before.at(u, v), a = after.at(u, v);
      if (b > 0 || a <= 0) continue;
      int changed_neighbours = 0;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) {
          const int x = u + du, y = v + dv;
          if ((du || dv) && x >= 0 && y >= 0 && x < w && y < h) changed_neighbours += both.at(x, y);
        }
      bool is_new = changed_neighbours >= p.min_changed_neighbours;  // 2a
      if (!is_new) {                                                                            // 2b
        float nearest = std::numeric_limits<float>::infinity();
        for (int y = std::max(0, v - p.window_px); y <= std::min(h - 1, v + p.window_px); ++y)
          for (int x = std::max(0, u - p.window_px); x <= std::min(w - 1, u + p.window_px); ++x)
            if (const float bz = before.at(x, y); bz > 0) nearest = std::min(nearest, bz);
        is_new = nearest < std::numeric_limits<float>::infinity() && nearest - a > change_threshold(p, nearest);
      }
      if (is_new) r.changed.at(u, v) = 1;
    }

  r.mask = open_mask(r.changed, p.opening_radius_px);
  auto segs = segments_from_mask(r.mask, after, camera, p.min_segment_px);
  if (!segs) return segs.error();
  r.segments = std::move(segs).value();
  return r;
}

}  // namespace hvs::match
