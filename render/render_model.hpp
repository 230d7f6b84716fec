#pragma once
// The renderable form of a Model: triangulated levels of detail shared by the GPU and the CPU reference
// renderer, so both draw exactly the same geometry. Point sets become oriented discs (one quad per point,
// cut to a circle in the fragment stage by the `disc` coordinate).
#include <cstdint>
#include <map>
#include <memory>
#include <vector>

#include "core/camera.hpp"
#include "core/model.hpp"
#include "core/pose.hpp"
#include "core/solid.hpp"

namespace hvs {

/// One vertex as the shaders see it (std430-compatible, 48 bytes).
struct RenderVertex {
  float pos[3];     ///< model frame [m]
  float normal[3];  ///< unit, model frame
  float uv[2];      ///< texture coordinate (v down), 0 when untextured
  float disc[2];    ///< disc coordinate in [-1,1]^2 for point-set quads; (0,0) for meshes
  uint8_t color[4]; ///< sRGB albedo: base colour x vertex colour, alpha 255
  uint32_t pad = 0;
};
static_assert(sizeof(RenderVertex) == 48);

struct RenderLevel {
  std::vector<RenderVertex> vertices;
  std::vector<uint32_t> indices;  ///< triangles
  double error_m = 0;             ///< geometric deviation from the full model [m]
};

struct LodParams {
  int max_levels = 5;              ///< levels including the full one
  double reduction = 0.25;         ///< triangle-count ratio between consecutive levels
  size_t min_triangles = 64;       ///< stop simplifying below this count
};

struct RenderModel {
  int model_id = 0;
  bool is_point_set = false;
  bool textured = false;
  bool photometric = false;          ///< model carries colour (Model::has_photometric)
  Image<Rgba8> texture;              ///< copy of the model's texture (1x1 white when untextured)
  std::vector<RenderLevel> levels;   ///< levels[0] is the full model
  OrientedBox obb;
  std::vector<CorrelationSite> sites;  ///< the model's correlation sites (model frame)
  double diameter = 0;
  double bounding_radius = 0;        ///< radius of a sphere about obb.center holding the model [m]
  std::shared_ptr<const SolidModel> solid;  ///< the model as a solid (core/solid.hpp); null for a surface without area
};

/// Builds the levels of detail (meshoptimizer's simplifier for meshes, thinned discs for point sets).
Result<RenderModel> build_render_model(const Model& model, const LodParams& params = {});

/// Coarsest level whose error, projected at the model's nearest depth under `pose`, stays below max_error_px.
int select_level(const RenderModel& model, const Camera& camera, const Pose& T_cam_model, double max_error_px);

/// Models by id, owned here; renderers borrow them.
class RenderModelLibrary {
 public:
  Status add(const Model& model, const LodParams& params = {});
  const RenderModel* find(int model_id) const;
  const std::map<int, std::unique_ptr<RenderModel>>& all() const { return models_; }
  /// Builds every model's solid grid now (RenderModel::solid; otherwise the first collision query builds it, inside
  /// the first verification that needs it). For a library prepared once and used for many frames.
  void prepare_solids() const;

 private:
  std::map<int, std::unique_ptr<RenderModel>> models_;
};

}  // namespace hvs
