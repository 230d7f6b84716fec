#pragma once
// glTF 2.0 binary (.glb) writer: meshes (triangles with normals, optional TEXCOORD_0 and COLOR_0) and point
// clouds (POINTS with COLOR_0), PBR base-colour materials with embedded PNG textures, a node tree with matrices
// and extras, perspective cameras. Output is deterministic (same document, same bytes). Used for the demo
// models (tools/) and for the verified scenes hvs exports (app/scene_export.hpp).
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/image.hpp"
#include "core/result.hpp"

namespace hvs {

struct GlbPrimitive {
  std::vector<Eigen::Vector3f> positions;  ///< [m]
  std::vector<Eigen::Vector3f> normals;    ///< unit, one per position; may be empty for points
  std::vector<Eigen::Vector2f> uvs;        ///< TEXCOORD_0 (v down, row 0 of the image at v = 0); may be empty
  std::vector<Rgba8> colors;               ///< COLOR_0 (sRGB bytes, written normalized); may be empty
  std::vector<uint32_t> indices;           ///< triangles, counter-clockwise seen from outside; empty for points
  bool points = false;                     ///< mode POINTS (no indices) instead of TRIANGLES
  int material = 0;                        ///< index into GlbDocument::materials; -1 = none
};

struct GlbMaterial {
  std::string name;
  std::array<double, 4> base_color_linear = {1, 1, 1, 1};  ///< baseColorFactor (linear RGBA, as glTF defines it)
  int image = -1;           ///< index into GlbDocument::png_images used as baseColorTexture; -1 = none
  double metallic = 0;      ///< metallicFactor
  double roughness = 0.7;   ///< roughnessFactor
  bool unlit = false;       ///< KHR_materials_unlit (point clouds)
};

struct GlbMesh {
  std::string name;
  std::vector<GlbPrimitive> primitives;
  nlohmann::json extras;  ///< written when not null
};

struct GlbCamera {
  std::string name;
  double yfov = 0.8;         ///< vertical field of view [rad]
  double aspect_ratio = 4.0 / 3.0;
  double znear = 0.01, zfar = 100;
};

struct GlbNode {
  std::string name;
  int mesh = -1;    ///< index into meshes; -1 = none
  int camera = -1;  ///< index into cameras; -1 = none
  Eigen::Matrix4d matrix = Eigen::Matrix4d::Identity();  ///< local transform (written when not the identity)
  std::vector<int> children;
  nlohmann::json extras;  ///< written when not null
};

struct GlbDocument {
  std::string generator = "hvs";
  std::vector<GlbMesh> meshes;
  std::vector<GlbMaterial> materials;
  std::vector<std::vector<uint8_t>> png_images;  ///< encoded PNG files
  std::vector<GlbCamera> cameras;
  std::vector<GlbNode> nodes;
  std::vector<int> roots;  ///< the scene's root nodes
  nlohmann::json scene_extras;  ///< scene.extras when not null
};

/// One mesh on one node, as the demo models are written.
struct GlbAsset {
  std::string name;                              ///< mesh and node name
  std::vector<GlbPrimitive> primitives;
  std::vector<GlbMaterial> materials;
  std::vector<std::vector<uint8_t>> png_images;  ///< encoded PNG files
  nlohmann::json mesh_extras;                    ///< written as mesh.extras when not null (e.g. hvs_sites)
  std::string generator = "hvs_make_assets";
};

/// sRGB 8-bit component -> linear value (for baseColorFactor).
double srgb_to_linear(uint8_t srgb);

/// The .glb bytes: 12-byte header, JSON chunk (space padded), BIN chunk (zero padded), 4-byte aligned views.
/// Errors name the mesh / node and what is inconsistent.
Result<std::vector<uint8_t>> encode_glb(const GlbDocument& doc);
Result<std::vector<uint8_t>> encode_glb(const GlbAsset& asset);
/// The bytes written to `path` (through a temporary file, renamed when complete).
Status write_file_bytes(const std::string& path, const std::vector<uint8_t>& bytes);
Status write_glb(const std::string& path, const GlbAsset& asset);

}  // namespace hvs
