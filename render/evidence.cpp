#include "render/evidence.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>

#include "render/hsv.hpp"

namespace hvs {
namespace {

/// (hue8, sat8, int8, covered) of tile pixel (iu, iv); from the colour when a renderer left `hsv` empty.
Rgba8 rendered_hsv(const TileRender& tile, int iu, int iv) {
  if (!tile.hsv.empty()) return tile.hsv.at(iu, iv);
  const Rgba8 c = tile.color.at(iu, iv);
  if (c.a == 0) return Rgba8{};
  return hsv8(Rgb8{c.r, c.g, c.b});
}

/// The tile's images have its roi's size and the roi lies inside the observed frame.
bool tile_consistent(const TileRender& tile, const ObservedFrame& obs) {
  const Rect& r = tile.roi;
  if (r.empty() || r.u0 < 0 || r.v0 < 0 || r.u0 + r.width > obs.depth.width || r.v0 + r.height > obs.depth.height)
    return false;
  const size_t n = static_cast<size_t>(r.width) * r.height;
  if (tile.depth.width != r.width || tile.depth.height != r.height || tile.depth.data.size() != n) return false;
  if (tile.color.width != r.width || tile.color.height != r.height || tile.color.data.size() != n) return false;
  if (!tile.hsv.empty() && (tile.hsv.width != r.width || tile.hsv.height != r.height || tile.hsv.data.size() != n))
    return false;
  return true;
}

/// The per-site tests of evidence.hpp, in their order.
SiteEvidence score_site(const ObservedFrame& obs, const TileRender& tile, const Pose& T_cam_model,
                        const CorrelationSite& site, int index, const EvidenceParams& params) {
  SiteEvidence e;
  e.site = index;
  const SiteProjection p = project_site(obs.camera, T_cam_model, site);
  e.u = p.u, e.v = p.v;
  const int W = obs.camera.width, H = obs.camera.height;
  if (!p.in_front || p.u < 0 || p.v < 0 || p.u >= W || p.v >= H) {
    e.visibility = SiteVisibility::OutsideFrame;
    return e;
  }
  const Rect& roi = tile.roi;
  auto in_tile = [&](int u, int v) {
    return u >= roi.u0 && v >= roi.v0 && u < roi.u0 + roi.width && v < roi.v0 + roi.height;
  };
  bool seen = false;
  for (int dv = -1; dv <= 1 && !seen; ++dv)
    for (int du = -1; du <= 1 && !seen; ++du) {
      const int u = p.u + du, v = p.v + dv;
      if (!in_tile(u, v) || !tile.covered(u - roi.u0, v - roi.v0)) continue;
      seen = std::abs(tile.depth.at(u - roi.u0, v - roi.v0) - p.z) < params.site_depth_m;
    }
  if (!seen) {
    e.visibility = SiteVisibility::SelfOccluded;
    return e;
  }
  const float d_obs = obs.depth.at(p.u, p.v);
  if (d_obs == 0.0f) {
    e.visibility = SiteVisibility::NoDepth;
    return e;
  }
  if (d_obs < p.z - depth_tolerance(params, p.z)) {
    e.visibility = SiteVisibility::Occluded;
    return e;
  }
  // Normalized cross-correlation of rendered and observed intensity over the window (integer box sums).
  const int r = ncc_window_samples(params, obs.stride) / 2;
  int64_t n = 0, sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  for (int v = std::max(0, p.v - r); v <= std::min(H - 1, p.v + r); ++v)
    for (int u = std::max(0, p.u - r); u <= std::min(W - 1, p.u + r); ++u) {
      int64_t a = 0;
      if (in_tile(u, v)) {
        const Rgba8 h = rendered_hsv(tile, u - roi.u0, v - roi.v0);
        if (h.a != 0) a = h.b;
      }
      const int64_t b = obs.hsv.at(u, v).b;
      ++n, sa += a, sb += b, saa += a * a, sbb += b * b, sab += a * b;
    }
  const int64_t var_a = n * saa - sa * sa, var_b = n * sbb - sb * sb;
  if (var_a < n * n || var_b < n * n) {
    e.visibility = SiteVisibility::Flat;
    return e;
  }
  e.visibility = SiteVisibility::Visible;
  e.ncc = static_cast<float>(static_cast<double>(n * sab - sa * sb) /
                             std::sqrt(static_cast<double>(var_a) * static_cast<double>(var_b)));
  return e;
}

}  // namespace

Status EvidenceParams::validate() const {
  auto bad = [](const std::string& what) { return Status(Error{"EvidenceParams: " + what}); };
  if (!(depth_inlier_m > 0) || !std::isfinite(depth_inlier_m))
    return bad("depth_inlier_m must be finite and > 0 (got " + std::to_string(depth_inlier_m) + ")");
  if (!(min_saturation >= 0 && min_saturation <= 1))
    return bad("min_saturation must be in [0, 1] (got " + std::to_string(min_saturation) + ")");
  if (!(hue_agreement_deg > 0 && hue_agreement_deg <= 90))
    return bad("hue_agreement_deg must be in (0, 90] (got " + std::to_string(hue_agreement_deg) + ")");
  if (ncc_window < 3 || ncc_window > kMaxNccWindow || ncc_window % 2 == 0)
    return bad("ncc_window must be odd and in [3, " + std::to_string(kMaxNccWindow) + "] (got " +
               std::to_string(ncc_window) + ")");
  if (!(depth_inlier_per_m2 >= 0) || !std::isfinite(depth_inlier_per_m2))
    return bad("depth_inlier_per_m2 must be finite and >= 0 (got " + std::to_string(depth_inlier_per_m2) + ")");
  if (!(site_depth_m > 0) || !std::isfinite(site_depth_m))
    return bad("site_depth_m must be finite and > 0 (got " + std::to_string(site_depth_m) + ")");
  if (Status s = holes.validate(); !s) return bad("holes: " + s.message());
  if (max_sites < 0 || max_sites > kMaxSites)
    return bad("max_sites must be in [0, " + std::to_string(kMaxSites) + "] (got " + std::to_string(max_sites) + ")");
  return {};
}

SiteProjection project_site(const Camera& camera, const Pose& T_cam_model, const CorrelationSite& site) {
  const Eigen::Vector3d p = T_cam_model * site.position.cast<double>();
  SiteProjection out;
  out.z = static_cast<float>(p.z());
  out.in_front = p.z() > 0;
  if (!out.in_front) return out;
  // Clamped before the conversion so that points near the camera plane cannot overflow an int.
  const double x = std::clamp(camera.fx * p.x() / p.z() + camera.cx, -1e6, 1e6);
  const double y = std::clamp(camera.fy * p.y() / p.z() + camera.cy, -1e6, 1e6);
  out.u = static_cast<int>(std::floor(x + 0.5));
  out.v = static_cast<int>(std::floor(y + 0.5));
  return out;
}

HypothesisEvidence score_tile(const ObservedFrame& observed, const TileRender& tile, const Pose& T_cam_model,
                              const std::vector<CorrelationSite>& sites, bool photometric,
                              const EvidenceParams& params) {
  HypothesisEvidence e;
  e.photometric = photometric && observed.has_color;
  if (!tile_consistent(tile, observed)) return e;
  const uint32_t min_sat8 = min_saturation8(params.min_saturation);
  const int agree8 = static_cast<int>(hue_agreement8(params.hue_agreement_deg));
  uint64_t hue_int = 0, gray_int = 0;  // sums of 128 f_C over hue pixels and of 255 f_C over gray pixels
  const Rect& roi = tile.roi;
  for (int iv = 0; iv < roi.height; ++iv) {
    for (int iu = 0; iu < roi.width; ++iu) {
      if (!tile.covered(iu, iv)) continue;
      ++e.rendered_px;
      const int u = roi.u0 + iu, v = roi.v0 + iv;
      const float d_obs = observed.depth.at(u, v);
      if (d_obs == 0.0f) {
        ++e.no_depth_px;
        continue;
      }
      const float d_hyp = tile.depth.at(iu, iv);
      const float diff = d_obs - d_hyp;
      if (!(std::abs(diff) < depth_tolerance(params, d_hyp))) {
        ++(diff < 0 ? e.occluded_px : e.conflict_px);
        continue;
      }
      ++e.inlier_px;
      if (!e.photometric) continue;
      const Rgba8 h = rendered_hsv(tile, iu, iv), o = observed.hsv.at(u, v);
      if (h.g >= min_sat8 && o.g >= min_sat8) {
        const int d = std::abs(static_cast<int>(h.r) - static_cast<int>(o.r)), circular = std::min(d, 256 - d);
        ++e.hue_px;
        if (circular <= agree8) ++e.hue_agree_px;
        hue_int += static_cast<uint64_t>(128 - circular);
      } else {
        ++e.gray_px;
        gray_int += static_cast<uint64_t>(255 - std::abs(static_cast<int>(h.b) - static_cast<int>(o.b)));
      }
    }
  }
  if (e.photometric) {
    e.hue_sum = static_cast<double>(hue_int) / 128.0;
    e.gray_sum = static_cast<double>(gray_int) / 255.0;
    e.score_sum = e.hue_sum + e.gray_sum;
    const size_t n_sites = std::min(sites.size(), static_cast<size_t>(std::max(params.max_sites, 0)));
    for (size_t i = 0; i < n_sites; ++i)
      e.sites.push_back(score_site(observed, tile, T_cam_model, sites[i], static_cast<int>(i), params));
  } else {
    e.score_sum = e.inlier_px;
  }
  return e;
}

}  // namespace hvs
