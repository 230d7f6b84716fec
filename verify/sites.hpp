#pragma once
// Automatic correlation sites for models that carry none: the few most distinctive, well-spread surface
// points of the model's rendered appearance (corners, texture, labels), found by rendering the model from
// several views with the CPU reference renderer and keeping the strongest Shi-Tomasi corners that are
// visible from more than one view and far enough apart.
//
// Steps (select_sites): render `views` views (directions on a Fibonacci sphere, camera at 2.5 bounding radii
// looking at the OBB centre, the verifier's RenderParams{} headlight shading, so corners of the geometry count
// as well as those of the texture); cv::cornerMinEigenVal (5x5 block, 3x3 Sobel) of the rendered intensity
// (luma, as in hsv.hpp); 7x7 local maxima of at least min_response whose 9x9 neighbourhood lies on the model
// with a depth range below 8 % of the diameter (no silhouette corners: the background behind a real object is
// unknown) and whose surface faces the camera (|cos| >= 0.3); back-projected through the rendered depth and the
// inverse pose to the model frame; each counted in every view where it is visible and a corner within 2 px;
// greedy selection by response, those seen from >= 2 views first (single-view ones only to reach 3 sites),
// min_separation apart; normal of the nearest vertex (among coincident vertices, the one whose face holds it).
#include <vector>

#include "core/model.hpp"
#include "core/result.hpp"

namespace hvs {

struct SiteSelectionParams {
  int max_sites = 8;             ///< sites to keep
  int views = 12;                ///< viewpoints on a sphere around the model
  int image_px = 200;            ///< side of the rendered views [px]
  double min_separation = 0.2;   ///< minimum distance between two sites, as a fraction of the diameter
  double min_response = 1e-3;    ///< weakest corner response kept (cv::cornerMinEigenVal on [0,1] intensity)
  /// prepare_models_for_verification only: give sites to models with a texture image only. On the vertex-coloured
  /// scans of LM-O and YCB-V (coarse colour on decimated meshes, so mostly shading corners) the selected sites do
  /// not correlate at the true poses (17 visible sites at the 6 coloured GT poses: NCC -0.38 ... 0.90, median
  /// 0.17), and 5 of those 6 true poses would be rejected with SiteBelowThreshold.
  bool textured_models_only = true;

  /// Checks ranges; the message names the field.
  Status validate() const;
};

/// Picks sites for `model` (its own sites are ignored). Deterministic. Empty for models without colour
/// (and for invalid params or empty models).
std::vector<CorrelationSite> select_sites(const Model& model, const SiteSelectionParams& params = {});

/// Gives every photometric model without sites the result of select_sites (models with sites, without colour,
/// or, with params.textured_models_only, without a texture image are left as they are): call before adding the
/// models to the RenderModelLibrary that verifies. Returns the number of models that got sites, or the params error.
Result<int> prepare_models_for_verification(std::vector<Model>& models, const SiteSelectionParams& params = {});

}  // namespace hvs
