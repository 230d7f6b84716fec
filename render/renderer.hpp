#pragma once
// What a renderer produces, and the interface shared by the Vulkan batch renderer and the CPU reference.
#include <optional>
#include <vector>

#include "core/camera.hpp"
#include "core/hypothesis.hpp"
#include "core/image.hpp"
#include "render/render_model.hpp"

namespace hvs {

struct RenderParams {
  double near_m = 0.01;        ///< near clip plane [m]
  double far_m = 50.0;         ///< far clip plane [m]
  int tile_padding_px = 2;     ///< ROI padding around the projected bounding box [px]
  float ambient = 0.3f;        ///< shading = ambient + (1 - ambient) * |n . v|, headlight at the camera
  bool use_lod = true;         ///< pick levels of detail by projected size (max_error_px)
  double rotation_tolerance = 1e-2;  ///< max |R^T R - I| accepted in hypothesis poses (real BOP GT: ~2e-3)
  double max_error_px = 1.0;   ///< LOD selection threshold: coarsest level whose error projects below this [px]

  Status validate() const;
};

/// One hypothesis rendered alone into its region-of-interest tile.
struct TileRender {
  int hypothesis = -1;     ///< index into the request's hypotheses
  Rect roi;                ///< where the tile sits in the frame; empty when the hypothesis is not in view
  int level = 0;           ///< level of detail drawn
  DepthImage depth;        ///< roi-sized, linear Z [m], 0 = empty
  Image<Rgba8> color;      ///< roi-sized, shaded sRGB albedo; alpha 255 = covered, 0 = empty (may be empty when
                           ///< hsv is not: a scorer's tiles, which draw no colour)
  Image<Rgba8> hsv;        ///< roi-sized, the shaded colour as (hue, saturation, intensity, covered), see hsv.hpp
  /// The plane whose alpha is the coverage: hsv when the tile has it, else the colour (they agree where both exist).
  const Image<Rgba8>& coverage() const { return hsv.empty() ? color : hsv; }
  bool covered(int u, int v) const { return coverage().at(u, v).a != 0; }
};

/// A set of hypotheses rendered together with mutual occlusion over the whole frame.
struct FullFrameRender {
  DepthImage depth;        ///< linear Z [m], 0 = empty
  Image<Rgba8> color;      ///< shaded colour, alpha 255 = covered
  Image<int32_t> instance; ///< index of the visible hypothesis + 1; 0 = background
};

/// ROI of a hypothesis: the bounding rectangle of its projected OBB corners, padded and clipped to the
/// frame. The whole frame when a corner lies behind the near plane; nullopt when entirely out of view.
std::optional<Rect> hypothesis_roi(const Camera& camera, const RenderModel& model, const Pose& T_cam_model,
                                   const RenderParams& params);
/// The same for a hypothesis of `library`; nullopt as well when it names a model the library lacks.
std::optional<Rect> hypothesis_roi(const Camera& camera, const RenderModelLibrary& library, const Hypothesis& h,
                                   const RenderParams& params);

class Renderer {
 public:
  virtual ~Renderer() = default;
  /// Renders each hypothesis alone into its own tile. Tiles come back in hypothesis order.
  virtual Result<std::vector<TileRender>> render_tiles(const Camera& camera, const std::vector<Hypothesis>& hyps) = 0;
  /// Renders all hypotheses together with mutual occlusion.
  virtual Result<FullFrameRender> render_full(const Camera& camera, const std::vector<Hypothesis>& hyps) = 0;
};

}  // namespace hvs
