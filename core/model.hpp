#pragma once
// A known object: triangle mesh or point set, with photometric attributes, in its own model frame [m].
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "core/image.hpp"
#include "core/result.hpp"

namespace hvs {

/// Oriented bounding box in the model frame: points p = center + axes * (s .* half_extents), |s_i| <= 1.
struct OrientedBox {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();   ///< [m]
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();  ///< columns are the box axes (a rotation)
  Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();  ///< [m]

  /// The 8 corners in the model frame.
  std::vector<Eigen::Vector3d> corners() const;
};

/// A point of the model whose rendered appearance is distinctive (corner, hole, label): checked by NCC.
struct CorrelationSite {
  Eigen::Vector3f position = Eigen::Vector3f::Zero();  ///< model frame [m]
  Eigen::Vector3f normal = Eigen::Vector3f::UnitZ();   ///< outward unit normal, model frame
  std::string name;                                    ///< optional label
};

enum class ModelKind { Mesh, PointSet };

struct Model {
  int id = 0;               ///< BOP obj_id or the id given at load
  std::string name;         ///< human-readable name
  std::string source_path;  ///< file it was loaded from
  ModelKind kind = ModelKind::Mesh;

  std::vector<Eigen::Vector3f> positions;  ///< vertices / points, model frame [m]
  std::vector<Eigen::Vector3f> normals;    ///< unit normals, one per position (computed when the file has none)
  std::vector<Rgba8> colors;               ///< per-vertex sRGB colour; empty when the file has none
  std::vector<Eigen::Vector2f> uvs;        ///< texture coordinates (glTF convention: v down); empty without texture
  std::vector<uint32_t> indices;           ///< triangles, 3 per face, counter-clockwise seen from outside; empty for point sets
  std::vector<float> radii;                ///< per-point disc radius [m]; point sets only

  Rgba8 base_color{255, 255, 255, 255};  ///< sRGB colour multiplied into vertex colour / texture
  bool has_base_color = false;           ///< the file gave a base colour (glTF baseColorFactor)
  Image<Rgba8> texture;                  ///< sRGB base-colour texture; empty when none

  OrientedBox obb;       ///< model-space oriented bounding box
  double diameter = 0;   ///< largest distance between two vertices [m]
  std::vector<CorrelationSite> sites;  ///< correlation sites; may be empty
  /// What finalize_model repaired, one sentence each (e.g. an inside-out mesh turned outward); the commands
  /// show them as warnings.
  std::vector<std::string> notes;

  size_t triangle_count() const { return indices.size() / 3; }
  size_t vertex_count() const { return positions.size(); }
  /// True when the model carries colour information (vertex colours, texture or an explicit base colour).
  bool has_photometric() const { return !colors.empty() || !texture.empty() || has_base_color; }
};

/// Completes and checks a model after loading: validates finiteness, index ranges and attribute sizes
/// (errors name `what`, usually the file), computes missing normals (area-weighted), the OBB and the diameter.
/// Zero or missing normals of a mesh come from its faces; those of a point set from a local PCA over ~12
/// neighbours, oriented away from the centroid. Point sets without radii get 0.7 x the mean nearest-neighbour
/// spacing (estimated on a voxel grid over up to 4096 sample points).
/// A mesh is turned outward when it is inside out, and a given vertex normal that points against its
/// triangles is turned round (orient_mesh_outward, defaults); each repair adds a sentence to Model::notes.
Status finalize_model(Model& model, const std::string& what);

/// When outward is defined for a mesh (orient_mesh_outward).
struct MeshOrientParams {
  /// Holes are closed by cones to the vertex centroid; beyond this share of border edges among all edges the
  /// mesh is a surface patch, not a solid with a few holes (a scan's open bottom is well below 1 %).
  double max_border_fraction = 0.05;
  /// ... and a |signed volume| below this share of the oriented box's volume has no sign to trust (a flat or
  /// thin open sheet). Solids fill 20-80 % of their box.
  double min_volume_fraction = 0.02;
};

/// Outward orientation of a mesh. Matching and shading trust that triangles wind counter-clockwise seen from
/// outside and that normals point out: a pose fit pairs observed points with camera-facing model points only,
/// so an inside-out model fits the inside of its surfaces (a thick L-bracket seen on its two inner faces lands
/// with its outer faces on them, shifted by its thickness towards the camera). The mesh, its vertices welded by
/// position, must be consistently wound (no edge used twice in one direction). Its holes (border edges) closed
/// by cones to the vertex centroid -- which add nothing to the signed volume about that point -- it is a closed
/// surface whose signed volume is positive exactly when it winds outward; a negative one is reversed (every
/// triangle, every normal). Then each vertex normal that points against its triangles' area-weighted normal is
/// negated. Inconsistently wound meshes, surface patches and sheets (MeshOrientParams) are left as they are.
/// Returns a sentence per change (empty: nothing changed).
std::vector<std::string> orient_mesh_outward(Model& model, const MeshOrientParams& params = {});

/// Largest distance between two of the points [m] (exact over the extreme points of 512 directions).
double point_set_diameter(const std::vector<Eigen::Vector3f>& points);

/// Minimum-volume box among the axis-aligned and the principal-axes boxes of the points.
OrientedBox fit_oriented_box(const std::vector<Eigen::Vector3f>& points);

}  // namespace hvs
