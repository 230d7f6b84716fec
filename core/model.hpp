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
Status finalize_model(Model& model, const std::string& what);

/// Largest distance between two of the points [m] (exact over the extreme points of 512 directions).
double point_set_diameter(const std::vector<Eigen::Vector3f>& points);

/// Minimum-volume box among the axis-aligned and the principal-axes boxes of the points.
OrientedBox fit_oriented_box(const std::vector<Eigen::Vector3f>& points);

}  // namespace hvs
