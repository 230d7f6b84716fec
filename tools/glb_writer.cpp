#include "tools/glb_writer.hpp"

#include <cmath>
#include <cstring>
#include <fstream>

namespace hvs::tools {
namespace {

constexpr int kFloat = 5126, kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;

/// The BIN chunk and the JSON arrays that describe it.
class BinBuilder {
 public:
  /// Appends raw bytes as a 4-byte aligned buffer view; returns its index.
  int add_view(const void* data, size_t bytes, int target) {
    while (bin_.size() % 4) bin_.push_back(0);
    nlohmann::json view = {{"buffer", 0}, {"byteOffset", bin_.size()}, {"byteLength", bytes}};
    if (target) view["target"] = target;
    const auto* p = static_cast<const uint8_t*>(data);
    bin_.insert(bin_.end(), p, p + bytes);
    views_.push_back(view);
    return static_cast<int>(views_.size()) - 1;
  }

  /// Float vectors of N components; POSITION gets min / max.
  template <int N>
  int add_vectors(const std::vector<Eigen::Matrix<float, N, 1>>& v, bool with_bounds) {
    std::vector<float> flat;
    flat.reserve(v.size() * N);
    for (const auto& x : v)
      for (int k = 0; k < N; ++k) flat.push_back(x[k]);
    const int view = add_view(flat.data(), flat.size() * sizeof(float), kArrayBuffer);
    nlohmann::json acc = {{"bufferView", view}, {"componentType", kFloat}, {"count", v.size()},
                          {"type", N == 2 ? "VEC2" : "VEC3"}};
    if (with_bounds && !v.empty()) {
      Eigen::Matrix<float, N, 1> lo = v[0], hi = v[0];
      for (const auto& x : v) lo = lo.cwiseMin(x), hi = hi.cwiseMax(x);
      acc["min"] = std::vector<float>(lo.data(), lo.data() + N);
      acc["max"] = std::vector<float>(hi.data(), hi.data() + N);
    }
    accessors_.push_back(acc);
    return static_cast<int>(accessors_.size()) - 1;
  }

  int add_indices(const std::vector<uint32_t>& idx) {
    const int view = add_view(idx.data(), idx.size() * sizeof(uint32_t), kElementArrayBuffer);
    accessors_.push_back(
        {{"bufferView", view}, {"componentType", kUnsignedInt}, {"count", idx.size()}, {"type", "SCALAR"}});
    return static_cast<int>(accessors_.size()) - 1;
  }

  std::vector<uint8_t> bin_;
  nlohmann::json views_ = nlohmann::json::array();
  nlohmann::json accessors_ = nlohmann::json::array();
};

void put_u32(std::vector<uint8_t>& out, uint32_t v) {
  for (int k = 0; k < 4; ++k) out.push_back(static_cast<uint8_t>(v >> (8 * k)));
}

Status check(const GlbAsset& a) {
  for (size_t i = 0; i < a.primitives.size(); ++i) {
    const GlbPrimitive& p = a.primitives[i];
    const std::string what = "glb '" + a.name + "' primitive " + std::to_string(i);
    const size_t n = p.positions.size();
    if (n == 0 || p.indices.empty() || p.indices.size() % 3) return Error{what + ": needs vertices and triangles"};
    if (p.normals.size() != n || (!p.uvs.empty() && p.uvs.size() != n))
      return Error{what + ": normals / uvs must have one entry per position"};
    for (uint32_t k : p.indices)
      if (k >= n) return Error{what + ": index " + std::to_string(k) + " out of range"};
    if (p.material < 0 || p.material >= static_cast<int>(a.materials.size()))
      return Error{what + ": material " + std::to_string(p.material) + " does not exist"};
  }
  for (const GlbMaterial& m : a.materials)
    if (m.image >= static_cast<int>(a.png_images.size())) return Error{"glb '" + a.name + "': missing image"};
  return {};
}

}  // namespace

double srgb_to_linear(uint8_t srgb) {
  const double c = srgb / 255.0;
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

Result<std::vector<uint8_t>> encode_glb(const GlbAsset& asset) {
  if (Status s = check(asset); !s) return s.error();
  BinBuilder bin;
  nlohmann::json prims = nlohmann::json::array();
  for (const GlbPrimitive& p : asset.primitives) {
    nlohmann::json attrs = {{"POSITION", bin.add_vectors<3>(p.positions, true)},
                            {"NORMAL", bin.add_vectors<3>(p.normals, false)}};
    if (!p.uvs.empty()) attrs["TEXCOORD_0"] = bin.add_vectors<2>(p.uvs, false);
    prims.push_back({{"attributes", attrs}, {"indices", bin.add_indices(p.indices)}, {"material", p.material},
                     {"mode", 4}});
  }
  nlohmann::json images = nlohmann::json::array(), textures = nlohmann::json::array();
  for (size_t i = 0; i < asset.png_images.size(); ++i) {
    const auto& png = asset.png_images[i];
    images.push_back({{"bufferView", bin.add_view(png.data(), png.size(), 0)}, {"mimeType", "image/png"}});
    textures.push_back({{"source", i}, {"sampler", 0}});
  }
  nlohmann::json materials = nlohmann::json::array();
  for (const GlbMaterial& m : asset.materials) {
    nlohmann::json pbr = {{"baseColorFactor", m.base_color_linear},
                          {"metallicFactor", m.metallic},
                          {"roughnessFactor", m.roughness}};
    if (m.image >= 0) pbr["baseColorTexture"] = {{"index", m.image}, {"texCoord", 0}};
    materials.push_back({{"name", m.name}, {"pbrMetallicRoughness", pbr}});
  }
  nlohmann::json mesh = {{"name", asset.name}, {"primitives", prims}};
  if (!asset.mesh_extras.is_null()) mesh["extras"] = asset.mesh_extras;

  nlohmann::json doc = {{"asset", {{"version", "2.0"}, {"generator", "hvs_make_assets"}}},
                        {"scene", 0},
                        {"scenes", {{{"nodes", {0}}}}},
                        {"nodes", {{{"name", asset.name}, {"mesh", 0}}}},
                        {"meshes", {mesh}},
                        {"materials", materials},
                        {"accessors", bin.accessors_},
                        {"bufferViews", bin.views_},
                        {"buffers", {{{"byteLength", 0}}}}};
  while (bin.bin_.size() % 4) bin.bin_.push_back(0);
  doc["buffers"][0]["byteLength"] = bin.bin_.size();
  if (!images.empty()) {
    doc["images"] = images;
    doc["textures"] = textures;
    // LINEAR filters, REPEAT wrapping (as the renderers sample).
    doc["samplers"] = {{{"magFilter", 9729}, {"minFilter", 9729}, {"wrapS", 10497}, {"wrapT", 10497}}};
  }

  std::string json = doc.dump();
  while (json.size() % 4) json.push_back(' ');
  std::vector<uint8_t> out;
  out.reserve(28 + json.size() + bin.bin_.size());
  put_u32(out, 0x46546C67u);  // "glTF"
  put_u32(out, 2);
  put_u32(out, static_cast<uint32_t>(12 + 8 + json.size() + 8 + bin.bin_.size()));
  put_u32(out, static_cast<uint32_t>(json.size()));
  put_u32(out, 0x4E4F534Au);  // "JSON"
  out.insert(out.end(), json.begin(), json.end());
  put_u32(out, static_cast<uint32_t>(bin.bin_.size()));
  put_u32(out, 0x004E4942u);  // "BIN\0"
  out.insert(out.end(), bin.bin_.begin(), bin.bin_.end());
  return out;
}

Status write_glb(const std::string& path, const GlbAsset& asset) {
  auto bytes = encode_glb(asset);
  if (!bytes) return bytes.error();
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return Error{"cannot open " + path + " for writing"};
  f.write(reinterpret_cast<const char*>(bytes->data()), static_cast<std::streamsize>(bytes->size()));
  if (!f) return Error{"cannot write " + path};
  return {};
}

}  // namespace hvs::tools
