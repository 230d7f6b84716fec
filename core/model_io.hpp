#pragma once
// Model loaders: glTF 2.0 (.gltf/.glb), PLY (ASCII and binary; BOP models in mm), PCD point sets.
// Every loader returns a finalized Model or an Error naming the file and the problem; none throws.
//
// Errors read "<path as given>: <problem>", e.g. "obj_000005.ply: face 17 references vertex 99999 but only
// 22831 vertices exist", "...: file is truncated: ...", "...: extension KHR_draco_mesh_compression is
// required but not supported", "...: file does not exist".
//
// Colour: Model colours are 8-bit sRGB. glTF baseColorFactor and COLOR_0 are linear and are converted;
// PLY/PCD colours are taken as sRGB already. Alpha is kept only for glTF materials with alphaMode BLEND or
// MASK (otherwise 255). Texture coordinates follow glTF: v down, (0,0) = top-left of the texture's first
// row; PLY texture_u/texture_v (and face `texcoord`) have v up and are flipped (v' = 1 - v).
#include <cstdint>
#include <string>

#include "core/file_access.hpp"
#include "core/model.hpp"

namespace hvs {

enum class LengthUnit { Metre, Millimetre };

struct ModelLoadOptions {
  int id = 0;                          ///< Model::id to assign
  std::string name;                    ///< Model::name; the file stem when empty
  LengthUnit units = LengthUnit::Metre;  ///< unit of the file's coordinates (BOP PLY: Millimetre)
  float point_radius = 0;              ///< disc radius for point sets [m]; 0 = estimated from point spacing
  size_t max_vertices = 20'000'000;    ///< refuse files with more vertices / points
  size_t max_triangles = 20'000'000;   ///< refuse files with more triangles
  uint64_t max_texture_pixels = uint64_t{1} << 26;  ///< refuse glTF textures with more pixels (checked on the header)
  uint64_t max_file_bytes = uint64_t{1} << 32;      ///< refuse model files (and glTF external buffers) larger than this
  /// Where glTF buffer / image uris and a PLY TextureFile may point (core/file_access.hpp): on disk the model's own
  /// folder; load_model_bytes always uses None.
  ExternalFiles external_files = ExternalFiles::SameFolder;
};

/// glTF 2.0: external (inside the file's folder, see ModelLoadOptions::external_files), embedded (.glb BIN chunk)
/// and data-URI buffers; all mesh primitives of the default
/// scene with node transforms flattened; baseColorFactor, COLOR_0, baseColorTexture + TEXCOORD_0;
/// correlation sites from the root node's or mesh's `extras.hvs_sites` ([{"position":[x,y,z],"normal":[..],"name":..}]).
/// Draco and other required extensions are rejected.
/// Site positions are in the frame of the object carrying them (a root node's frame, after its transform;
/// a mesh's own frame, under the first node instancing it) and go through the same transforms as the geometry.
/// Primitives are merged into one mesh. One base colour shared by all primitives becomes Model::base_color;
/// differing ones are baked (x COLOR_0) into per-vertex colours with base_color white. The texture used by
/// most triangles becomes Model::texture; primitives without it map to two white rows appended below it, and
/// other textures are sampled per vertex into the vertex colours. has_base_color = some primitive has a material.
Result<Model> load_gltf(const std::string& path, const ModelLoadOptions& options = {});

/// PLY: x y z [nx ny nz] [red green blue [alpha]] [texture_u texture_v | s t]; faces as
/// `vertex_indices` / `vertex_index` lists (polygons fanned into triangles). No faces = point set.
/// Correlation sites from a sidecar `<file>.sites.json` when present ({"sites":[..]}, positions in file units).
/// A texture named by `comment TextureFile x.png` is read (next to the file) when texture coordinates exist.
/// Float colour properties are taken as [0,1], 16-bit ones scaled to 8 bits.
Result<Model> load_ply(const std::string& path, const ModelLoadOptions& options = {});

/// PCD v0.6/v0.7: ascii, binary and binary_compressed; fields x y z, optional normal_x/y/z and rgb/rgba.
/// Always a point set; NaN points are dropped (an infinite coordinate is an error); NaN normals are recomputed.
/// rgb/rgba is the packed 0x00RRGGBB in the field's 32 bits; alpha is set to 255.
Result<Model> load_pcd(const std::string& path, const ModelLoadOptions& options = {});

/// Dispatches on the extension (.gltf, .glb, .ply, .pcd).
Result<Model> load_model(const std::string& path, const ModelLoadOptions& options = {});

/// A model file held in memory, as a client sends it: `format` "glb", "gltf" or "ply"; `name` stands for the file
/// in every error ("upload: buffers[0].uri: ..."), so that no server path is ever named. Self-contained whatever
/// options.external_files says: a glTF uri that is not a data: URI, or a PLY TextureFile that the model maps, is
/// refused naming the field; nothing but `bytes` is read (no sites sidecar either).
Result<Model> load_model_bytes(const std::string& bytes, const std::string& format, const std::string& name,
                               const ModelLoadOptions& options = {});

/// One node instance of a glTF scene (depth-first from the default scene's roots): its global transform
/// (glTF units and axes) and its extras as JSON text ("" when none). For reading back exported scenes.
struct GltfNodeInfo {
  int index = -1;  ///< in the file's nodes
  std::string name;
  int mesh = -1, camera = -1;
  Eigen::Matrix4d global = Eigen::Matrix4d::Identity();
  std::string extras_json;
};
Result<std::vector<GltfNodeInfo>> read_gltf_nodes(const std::string& path);

}  // namespace hvs
