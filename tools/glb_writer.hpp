#pragma once
// Minimal glTF 2.0 binary (.glb) writer: triangle meshes with normals, optional TEXCOORD_0, PBR base colour
// materials and embedded PNG textures. One mesh, one node, one scene. Output is deterministic.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/result.hpp"

namespace hvs::tools {

struct GlbPrimitive {
  std::vector<Eigen::Vector3f> positions;  ///< [m]
  std::vector<Eigen::Vector3f> normals;    ///< unit, one per position
  std::vector<Eigen::Vector2f> uvs;        ///< TEXCOORD_0 (v down, row 0 of the image at v = 0); may be empty
  std::vector<uint32_t> indices;           ///< triangles, counter-clockwise seen from outside
  int material = 0;                        ///< index into GlbAsset::materials
};

struct GlbMaterial {
  std::string name;
  std::array<double, 4> base_color_linear = {1, 1, 1, 1};  ///< baseColorFactor (linear RGBA, as glTF defines it)
  int image = -1;           ///< index into GlbAsset::png_images used as baseColorTexture; -1 = none
  double metallic = 0;      ///< metallicFactor
  double roughness = 0.7;   ///< roughnessFactor
};

struct GlbAsset {
  std::string name;                              ///< mesh and node name
  std::vector<GlbPrimitive> primitives;
  std::vector<GlbMaterial> materials;
  std::vector<std::vector<uint8_t>> png_images;  ///< encoded PNG files
  nlohmann::json mesh_extras;                    ///< written as mesh.extras when not null (e.g. hvs_sites)
};

/// sRGB 8-bit component -> linear value (for baseColorFactor).
double srgb_to_linear(uint8_t srgb);

/// The .glb bytes: 12-byte header, JSON chunk (space padded), BIN chunk (zero padded), 4-byte aligned views.
Result<std::vector<uint8_t>> encode_glb(const GlbAsset& asset);
/// encode_glb() written to `path`.
Status write_glb(const std::string& path, const GlbAsset& asset);

}  // namespace hvs::tools
