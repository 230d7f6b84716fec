#pragma once
// Pictures of a verification (ECOSYSTEM.md §6): the hypotheses' contours over the colour image, and the
// depth error of the accepted scene.
#include <string>
#include <vector>

#include "core/frame.hpp"
#include "render/evidence.hpp"
#include "render/renderer.hpp"
#include "verify/verifier.hpp"

namespace hvs::pipeline {

/// One hypothesis as the overlay shows it.
struct OverlayItem {
  const TileRender* tile = nullptr;  ///< its rendered silhouette (alone); null or empty roi = not in view
  int obj_id = 0;
  double score = 0;                  ///< verification score
  bool accepted = false;
  std::string reason;                ///< reject reason name; shown for rejected hypotheses
  std::vector<SiteEvidence> sites;   ///< only the visible ones are drawn
};

/// Contours (green accepted, red rejected; accepted ones lightly filled) over the colour image (the depth in
/// grey for range-only frames), an "obj_id score" label per hypothesis, and the visible correlation sites as
/// small squares with their NCC (green >= min_site_ncc, red below). Writes a PNG of the frame's size.
/// `segments` (optional): pixel regions (row-major indices) drawn first, each tinted and outlined in its own
/// colour and labelled "S<index>".
Status write_overlay(const std::string& path, const Frame& frame, const std::vector<OverlayItem>& items,
                     double min_site_ncc, const std::vector<std::vector<int>>& segments = {});

/// rendered - observed [mm] where both have depth, blue (rendered nearer) - white - red (rendered farther),
/// clipped at +-clip_m (the depth tolerance); black where the rendered scene has no observed depth; elsewhere the colour image,
/// dimmed. A colour bar and the min / median / mean / max of |diff|. Writes a PNG of the frame's size.
Status write_depth_error(const std::string& path, const Frame& frame, const DepthImage& rendered, double clip_m);

/// Both pictures of a verified frame: `base`_overlay.png (every hypothesis, rendered alone) and
/// `base`_depth_error.png (the accepted ones rendered together, clipped at the depth tolerance at their median
/// depth). Returns the two paths.
Result<std::vector<std::string>> write_verification_pictures(Renderer& renderer, const std::string& base,
                                                             const Frame& frame, const std::vector<Hypothesis>& hyps,
                                                             const std::vector<HypothesisResult>& results,
                                                             const VerifyParams& params);

}  // namespace hvs::pipeline
