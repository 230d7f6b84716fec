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
/// small squares with their NCC (green >= min_site_ncc, red below). An image of the frame's size.
/// `segments` (optional): pixel regions (row-major indices) drawn first, each tinted and outlined in its own
/// colour and labelled "S<index>".
ColorImage draw_overlay(const Frame& frame, const std::vector<OverlayItem>& items, double min_site_ncc,
                        const std::vector<std::vector<int>>& segments = {});

/// rendered - observed [mm] where both have depth, blue (rendered nearer) - white - red (rendered farther),
/// clipped at +-clip_m (the depth tolerance); black where the rendered scene has no observed depth; elsewhere the
/// colour image, dimmed. A colour bar and the min / median / mean / max of |diff|. An image of the frame's size.
Result<ColorImage> draw_depth_error(const Frame& frame, const DepthImage& rendered, double clip_m);

/// Both pictures of a verified frame.
struct VerificationPictures {
  ColorImage overlay;      ///< every hypothesis, rendered alone
  ColorImage depth_error;  ///< the accepted ones rendered together, clipped at the depth tolerance at their median depth
};
Result<VerificationPictures> verification_pictures(Renderer& renderer, const Frame& frame,
                                                   const std::vector<Hypothesis>& hyps,
                                                   const std::vector<HypothesisResult>& results,
                                                   const VerifyParams& params);

/// The overlay of a recognition: its segments tinted and outlined ("S<id>"), the recognised objects' contours
/// with their scores (`scores[h]`: the one shown for hyps[h]) and sites. `segments`: pixel indices per segment.
Result<ColorImage> recognition_overlay(Renderer& renderer, const Frame& frame, const std::vector<Hypothesis>& hyps,
                                       const std::vector<HypothesisResult>& results,
                                       const std::vector<double>& scores,
                                       const std::vector<std::vector<int>>& segments, double min_site_ncc);

}  // namespace hvs::pipeline
