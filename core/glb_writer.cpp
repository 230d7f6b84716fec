#include "core/glb_writer.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

namespace hvs {
namespace {

constexpr int kFloat = 5126, kUnsignedInt = 5125, kUnsignedByte = 5121;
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

  /// COLOR_0 as normalized unsigned bytes (VEC4).
  int add_colors(const std::vector<Rgba8>& c) {
    std::vector<uint8_t> flat;
    flat.reserve(c.size() * 4);
    for (const Rgba8& x : c) flat.insert(flat.end(), {x.r, x.g, x.b, x.a});
    const int view = add_view(flat.data(), flat.size(), kArrayBuffer);
    accessors_.push_back({{"bufferView", view},
                          {"componentType", kUnsignedByte},
                          {"normalized", true},
                          {"count", c.size()},
                          {"type", "VEC4"}});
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

Status check(const GlbDocument& d) {
  for (size_t m = 0; m < d.meshes.size(); ++m)
    for (size_t i = 0; i < d.meshes[m].primitives.size(); ++i) {
      const GlbPrimitive& p = d.meshes[m].primitives[i];
      const std::string what = "glb mesh '" + d.meshes[m].name + "' primitive " + std::to_string(i);
      const size_t n = p.positions.size();
      if (n == 0) return Error{what + ": no vertices"};
      if (!p.points && (p.indices.empty() || p.indices.size() % 3)) return Error{what + ": needs triangles"};
      if (p.points && !p.indices.empty()) return Error{what + ": a point primitive has no indices"};
      if ((!p.points && p.normals.size() != n) || (p.points && !p.normals.empty() && p.normals.size() != n) ||
          (!p.uvs.empty() && p.uvs.size() != n) || (!p.colors.empty() && p.colors.size() != n))
        return Error{what + ": normals / uvs / colours must have one entry per position"};
      for (uint32_t k : p.indices)
        if (k >= n) return Error{what + ": index " + std::to_string(k) + " out of range"};
      for (const auto& x : p.positions)
        if (!x.allFinite()) return Error{what + ": non-finite position"};
      if (p.material < -1 || p.material >= static_cast<int>(d.materials.size()))
        return Error{what + ": material " + std::to_string(p.material) + " does not exist"};
    }
  for (const GlbMaterial& m : d.materials)
    if (m.image >= static_cast<int>(d.png_images.size())) return Error{"glb material '" + m.name + "': missing image"};
  const int nodes = static_cast<int>(d.nodes.size());
  for (int i = 0; i < nodes; ++i) {
    const GlbNode& n = d.nodes[i];
    const std::string what = "glb node " + std::to_string(i) + " '" + n.name + "'";
    if (n.mesh >= static_cast<int>(d.meshes.size())) return Error{what + ": mesh does not exist"};
    if (n.camera >= static_cast<int>(d.cameras.size())) return Error{what + ": camera does not exist"};
    if (!n.matrix.allFinite()) return Error{what + ": non-finite matrix"};
    for (int c : n.children)
      if (c <= i || c >= nodes) return Error{what + ": children must come after their parent"};
  }
  for (int r : d.roots)
    if (r < 0 || r >= nodes) return Error{"glb scene names node " + std::to_string(r) + ", which does not exist"};
  return {};
}

}  // namespace

double srgb_to_linear(uint8_t srgb) {
  const double c = srgb / 255.0;
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

Result<std::vector<uint8_t>> encode_glb(const GlbDocument& d) {
  if (Status s = check(d); !s) return s.error();
  BinBuilder bin;
  nlohmann::json meshes = nlohmann::json::array();
  for (const GlbMesh& m : d.meshes) {
    nlohmann::json prims = nlohmann::json::array();
    for (const GlbPrimitive& p : m.primitives) {
      nlohmann::json attrs = {{"POSITION", bin.add_vectors<3>(p.positions, true)}};
      if (!p.normals.empty()) attrs["NORMAL"] = bin.add_vectors<3>(p.normals, false);
      if (!p.uvs.empty()) attrs["TEXCOORD_0"] = bin.add_vectors<2>(p.uvs, false);
      if (!p.colors.empty()) attrs["COLOR_0"] = bin.add_colors(p.colors);
      nlohmann::json prim = {{"attributes", attrs}, {"mode", p.points ? 0 : 4}};
      if (!p.points) prim["indices"] = bin.add_indices(p.indices);
      if (p.material >= 0) prim["material"] = p.material;
      prims.push_back(prim);
    }
    nlohmann::json mesh = {{"name", m.name}, {"primitives", prims}};
    if (!m.extras.is_null()) mesh["extras"] = m.extras;
    meshes.push_back(mesh);
  }
  nlohmann::json images = nlohmann::json::array(), textures = nlohmann::json::array();
  for (size_t i = 0; i < d.png_images.size(); ++i) {
    const auto& png = d.png_images[i];
    images.push_back({{"bufferView", bin.add_view(png.data(), png.size(), 0)}, {"mimeType", "image/png"}});
    textures.push_back({{"source", i}, {"sampler", 0}});
  }
  bool unlit = false;
  nlohmann::json materials = nlohmann::json::array();
  for (const GlbMaterial& m : d.materials) {
    nlohmann::json pbr = {{"baseColorFactor", m.base_color_linear},
                          {"metallicFactor", m.metallic},
                          {"roughnessFactor", m.roughness}};
    if (m.image >= 0) pbr["baseColorTexture"] = {{"index", m.image}, {"texCoord", 0}};
    nlohmann::json mat = {{"name", m.name}, {"pbrMetallicRoughness", pbr}};
    if (m.unlit) mat["extensions"] = {{"KHR_materials_unlit", nlohmann::json::object()}}, unlit = true;
    materials.push_back(mat);
  }
  nlohmann::json nodes = nlohmann::json::array();
  for (const GlbNode& n : d.nodes) {
    nlohmann::json j = {{"name", n.name}};
    if (n.mesh >= 0) j["mesh"] = n.mesh;
    if (n.camera >= 0) j["camera"] = n.camera;
    if (!n.matrix.isIdentity(0)) {
      std::vector<double> m(16);
      for (int k = 0; k < 16; ++k) m[k] = n.matrix(k % 4, k / 4);  // column-major
      j["matrix"] = m;
    }
    if (!n.children.empty()) j["children"] = n.children;
    if (!n.extras.is_null()) j["extras"] = n.extras;
    nodes.push_back(j);
  }
  nlohmann::json scene = {{"nodes", d.roots}};
  if (!d.scene_extras.is_null()) scene["extras"] = d.scene_extras;

  nlohmann::json doc = {{"asset", {{"version", "2.0"}, {"generator", d.generator}}},
                        {"scene", 0},
                        {"scenes", {scene}},
                        {"nodes", nodes},
                        {"accessors", bin.accessors_},
                        {"bufferViews", bin.views_},
                        {"buffers", {{{"byteLength", 0}}}}};
  if (!meshes.empty()) doc["meshes"] = meshes;
  if (!materials.empty()) doc["materials"] = materials;
  if (unlit) doc["extensionsUsed"] = {"KHR_materials_unlit"};
  if (!d.cameras.empty()) {
    nlohmann::json cams = nlohmann::json::array();
    for (const GlbCamera& c : d.cameras)
      cams.push_back({{"name", c.name},
                      {"type", "perspective"},
                      {"perspective",
                       {{"yfov", c.yfov}, {"aspectRatio", c.aspect_ratio}, {"znear", c.znear}, {"zfar", c.zfar}}}});
    doc["cameras"] = cams;
  }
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

Result<std::vector<uint8_t>> encode_glb(const GlbAsset& a) {
  GlbDocument d;
  d.generator = a.generator;
  d.meshes.push_back({a.name, a.primitives, a.mesh_extras});
  d.materials = a.materials;
  d.png_images = a.png_images;
  GlbNode node;
  node.name = a.name;
  node.mesh = 0;
  d.nodes.push_back(node);
  d.roots = {0};
  return encode_glb(d);
}

Status write_file_bytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  const std::string tmp = path + ".part";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return Error{"cannot open " + tmp + " for writing"};
    f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    f.flush();
    if (!f) return Error{"cannot write " + tmp};
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return Error{"cannot rename " + tmp + " to " + path};
  return {};
}

Status write_glb(const std::string& path, const GlbAsset& asset) {
  auto bytes = encode_glb(asset);
  if (!bytes) return bytes.error();
  return write_file_bytes(path, *bytes);
}

}  // namespace hvs
