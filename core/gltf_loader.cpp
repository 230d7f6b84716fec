// glTF 2.0 loader (.gltf / .glb): the scene graph of a parsed file (core/gltf_parse.hpp, which also checks the
// file before and while tinygltf reads it) into one Model in the model frame.
#include "core/gltf_accessor.hpp"
#include "core/gltf_parse.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include "core/file_access.hpp"
#include "core/loader_util.hpp"
#include "core/model_io.hpp"

namespace hvs {
namespace {

struct Material {
  Eigen::Vector4d factor = Eigen::Vector4d::Ones();  ///< linear RGBA baseColorFactor
  int image = -1;                                    ///< baseColorTexture's image
  int tex_coord = 0;                                 ///< TEXCOORD_n set of that texture
  bool explicit_material = false;
  bool opaque = true;  ///< alphaMode OPAQUE: every alpha (factor, COLOR_0, texture) is ignored, i.e. 1
};

/// One primitive after transforming into the model frame.
struct Part {
  std::vector<Eigen::Vector3f> positions, normals;
  std::vector<Eigen::Vector4d> color0;  ///< linear RGBA, empty when absent
  std::vector<Eigen::Vector2f> uvs;     ///< empty when untextured
  std::vector<uint32_t> indices;
  Material material;
};

class GltfBuilder {
 public:
  GltfBuilder(const tinygltf::Model& gm, const std::string& path, const ModelLoadOptions& o)
      : gm_(gm), path_(path), opt_(o), scale_(detail::unit_scale(o.units)) {}

  Status build(Model& m) {
    std::vector<int> roots;
    const int scene = gm_.defaultScene >= 0 ? gm_.defaultScene : (gm_.scenes.empty() ? -1 : 0);
    if (scene >= static_cast<int>(gm_.scenes.size()))
      return fail("default scene " + std::to_string(scene) + " does not exist");
    if (scene >= 0) {
      roots = gm_.scenes[scene].nodes;
    } else {  // no scenes: every node that is nobody's child
      std::vector<bool> child(gm_.nodes.size(), false);
      for (const auto& n : gm_.nodes)
        for (int c : n.children)
          if (c >= 0 && c < static_cast<int>(child.size())) child[c] = true;
      for (size_t i = 0; i < child.size(); ++i)
        if (!child[i]) roots.push_back(static_cast<int>(i));
    }
    for (int r : roots) {
      if (r < 0 || r >= static_cast<int>(gm_.nodes.size()))
        return fail("scene names node " + std::to_string(r) + ", which does not exist");
      if (Status s = visit(r, Eigen::Matrix4d::Identity(), 0); !s) return s;
    }
    if (parts_.empty()) return fail("the default scene has no triangle mesh");
    return merge(m);
  }

 private:
  Error fail(const std::string& msg) const { return Error{path_ + ": " + msg}; }


 public:
  static Eigen::Matrix4d local_transform(const tinygltf::Node& n) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    if (n.matrix.size() == 16) {
      for (int i = 0; i < 16; ++i) m(i % 4, i / 4) = n.matrix[i];  // column-major
      return m;
    }
    Eigen::Affine3d a = Eigen::Affine3d::Identity();
    if (n.translation.size() == 3) a.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
    if (n.rotation.size() == 4) {
      const Eigen::Quaterniond q(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);  // stored x y z w
      if (q.norm() > 0) a.rotate(q.normalized());
    }
    if (n.scale.size() == 3) a.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
    return a.matrix();
  }

 private:

  Status visit(int idx, const Eigen::Matrix4d& parent, int depth) {
    if (depth > 128)
      return fail("node hierarchy is deeper than 128 levels or has a cycle (node " + std::to_string(idx) + ")");
    if (++visits_ > 1'000'000) return fail("node hierarchy expands to more than a million node instances");
    const tinygltf::Node& n = gm_.nodes[idx];
    const Eigen::Matrix4d global = parent * local_transform(n);
    if (!global.allFinite()) return fail("node " + std::to_string(idx) + " has a non-finite transform");
    if (depth == 0)  // sites on a root node live in that node's frame
      if (Status s = sites_from(n.extras, global, "node " + std::to_string(idx)); !s) return s;
    if (n.mesh >= 0) {
      if (n.mesh >= static_cast<int>(gm_.meshes.size()))
        return fail("node " + std::to_string(idx) + " names mesh " + std::to_string(n.mesh) + ", which does not exist");
      if (Status s = add_mesh(n.mesh, global); !s) return s;
    }
    for (int c : n.children) {
      if (c < 0 || c >= static_cast<int>(gm_.nodes.size()))
        return fail("node " + std::to_string(idx) + " has child " + std::to_string(c) + ", which does not exist");
      if (Status s = visit(c, global, depth + 1); !s) return s;
    }
    return Status::Ok();
  }

  Material material_of(int index) const {
    Material mat;
    if (index < 0 || index >= static_cast<int>(gm_.materials.size())) return mat;
    const auto& pbr = gm_.materials[index].pbrMetallicRoughness;
    mat.explicit_material = true;
    mat.opaque = gm_.materials[index].alphaMode != "BLEND" && gm_.materials[index].alphaMode != "MASK";
    if (pbr.baseColorFactor.size() == 4)
      mat.factor = Eigen::Vector4d(pbr.baseColorFactor[0], pbr.baseColorFactor[1], pbr.baseColorFactor[2],
                                   pbr.baseColorFactor[3]);
    const int tex = pbr.baseColorTexture.index;
    if (tex >= 0 && tex < static_cast<int>(gm_.textures.size())) {
      const int src = gm_.textures[tex].source;
      if (src >= 0 && src < static_cast<int>(gm_.images.size())) mat.image = src;
      mat.tex_coord = pbr.baseColorTexture.texCoord;
    }
    return mat;
  }

  Status add_mesh(int mesh, const Eigen::Matrix4d& M) {
    const Eigen::Matrix3d L = M.topLeftCorner<3, 3>();
    const double det = L.determinant();
    if (std::abs(det) < 1e-300) return Status::Ok();    // collapsed by a zero scale: nothing visible
    const Eigen::Matrix3d N = L.inverse().transpose();  // normals transform by the inverse transpose
    const tinygltf::Mesh& gmesh = gm_.meshes[mesh];
    if (seen_meshes_.insert(mesh).second)
      if (Status s = sites_from(gmesh.extras, M, "mesh " + std::to_string(mesh)); !s) return s;
    for (size_t pi = 0; pi < gmesh.primitives.size(); ++pi) {
      const tinygltf::Primitive& prim = gmesh.primitives[pi];
      const std::string what = path_ + ": mesh " + std::to_string(mesh) + " primitive " + std::to_string(pi);
      const int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
      if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
          mode != TINYGLTF_MODE_TRIANGLE_FAN) {
        static const char* names[] = {"POINTS", "LINES", "LINE_LOOP", "LINE_STRIP"};
        return Error{what + ": primitive mode " + (mode >= 0 && mode < 4 ? names[mode] : std::to_string(mode)) +
                     " is not supported (triangles only)"};
      }
      auto attr = prim.attributes.find("POSITION");
      if (attr == prim.attributes.end()) return Error{what + ": has no POSITION attribute"};
      const size_t budget = opt_.max_vertices - std::min(opt_.max_vertices, vertex_total_);
      if (attr->second >= 0 && attr->second < static_cast<int>(gm_.accessors.size()) &&
          gm_.accessors[attr->second].count > budget)
        return fail("more than " + std::to_string(opt_.max_vertices) + " vertices (ModelLoadOptions::max_vertices)");
      Result<detail::AccessorData> pos = detail::read_accessor(gm_, attr->second, what + " POSITION", budget);
      if (!pos) return pos.error();
      if (pos->components != 3) return Error{what + ": POSITION must be VEC3"};
      const size_t n = pos->count;
      vertex_total_ += n;
      Part part;
      part.material = material_of(prim.material);
      if (part.material.opaque) part.material.factor[3] = 1.0;
      part.positions.resize(n);
      for (size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d p(pos->values[3 * i], pos->values[3 * i + 1], pos->values[3 * i + 2]);
        part.positions[i] = ((L * p + M.topRightCorner<3, 1>()) * scale_).cast<float>();
      }
      auto optional_attr = [&](const std::string& name, int min_c, int max_c) -> Result<detail::AccessorData> {
        auto it = prim.attributes.find(name);
        if (it == prim.attributes.end()) return detail::AccessorData{};
        Result<detail::AccessorData> d = detail::read_accessor(gm_, it->second, what + " " + name, n);
        if (!d) return d.error();
        if (d->components < min_c || d->components > max_c || d->count != n)
          return Error{what + ": " + name + " has " + std::to_string(d->count) + " elements of " +
                       std::to_string(d->components) + " components; expected " + std::to_string(n)};
        return d;
      };
      Result<detail::AccessorData> nrm = optional_attr("NORMAL", 3, 3);
      if (!nrm) return nrm.error();
      for (size_t i = 0; i < nrm->count; ++i) {
        const Eigen::Vector3d v =
            N * Eigen::Vector3d(nrm->values[3 * i], nrm->values[3 * i + 1], nrm->values[3 * i + 2]);
        part.normals.push_back(v.norm() > 0 ? Eigen::Vector3f(v.normalized().cast<float>()) : Eigen::Vector3f::Zero());
      }
      Result<detail::AccessorData> col = optional_attr("COLOR_0", 3, 4);
      if (!col) return col.error();
      for (size_t i = 0; i < col->count; ++i) {
        const double* c = &col->values[i * col->components];
        part.color0.emplace_back(c[0], c[1], c[2], col->components == 4 && !part.material.opaque ? c[3] : 1.0);
      }
      if (part.material.image >= 0) {
        Result<detail::AccessorData> uv = optional_attr("TEXCOORD_" + std::to_string(part.material.tex_coord), 2, 2);
        if (!uv) return uv.error();
        for (size_t i = 0; i < uv->count; ++i) part.uvs.emplace_back(uv->values[2 * i], uv->values[2 * i + 1]);
        if (part.uvs.empty()) part.material.image = -1;  // a texture without coordinates cannot be mapped
      }
      std::vector<uint32_t> idx;
      if (prim.indices >= 0) {
        Result<std::vector<uint32_t>> r =
            detail::read_index_accessor(gm_, prim.indices, what + " indices", 3 * opt_.max_triangles);
        if (!r) return r.error();
        idx = std::move(*r);
      } else {
        idx.resize(n);
        for (size_t i = 0; i < n; ++i) idx[i] = static_cast<uint32_t>(i);
      }
      for (size_t i = 0; i < idx.size(); ++i) {
        if (idx[i] >= n) {
          std::ostringstream os;
          os << what << ": index " << i << " references vertex " << idx[i] << " but only " << n
             << " vertices exist (index out of range)";
          return Error{os.str()};
        }
      }
      if (Status s = triangulate(mode, idx, det < 0, part.indices, what); !s) return s;
      triangle_total_ += part.indices.size() / 3;
      if (triangle_total_ > opt_.max_triangles)
        return fail("more than " + std::to_string(opt_.max_triangles) + " triangles (ModelLoadOptions::max_triangles)");
      parts_.push_back(std::move(part));
    }
    return Status::Ok();
  }

  static Status triangulate(int mode, const std::vector<uint32_t>& idx, bool flip, std::vector<uint32_t>& out,
                            const std::string& what) {
    auto emit = [&](uint32_t a, uint32_t b, uint32_t c) {
      if (flip) std::swap(b, c);  // a mirroring transform turns CCW into CW: restore CCW
      out.insert(out.end(), {a, b, c});
    };
    if (mode == TINYGLTF_MODE_TRIANGLES) {
      if (idx.size() % 3 != 0) return Error{what + ": " + std::to_string(idx.size()) + " indices, not a multiple of 3"};
      for (size_t i = 0; i < idx.size(); i += 3) emit(idx[i], idx[i + 1], idx[i + 2]);
    } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
      for (size_t i = 2; i < idx.size(); ++i)
        (i % 2 == 0) ? emit(idx[i - 2], idx[i - 1], idx[i]) : emit(idx[i - 1], idx[i - 2], idx[i]);
    } else {  // fan
      for (size_t i = 2; i < idx.size(); ++i) emit(idx[0], idx[i - 1], idx[i]);
    }
    return Status::Ok();
  }

  /// extras.hvs_sites: [{"position":[x,y,z],"normal":[x,y,z],"name":".."}], in the frame of the object carrying them.
  Status sites_from(const tinygltf::Value& extras, const Eigen::Matrix4d& M, const std::string& owner) {
    if (!extras.IsObject() || !extras.Has("hvs_sites")) return Status::Ok();
    const tinygltf::Value& list = extras.Get("hvs_sites");
    const std::string what = path_ + ": " + owner + " extras.hvs_sites";
    if (!list.IsArray()) return Error{what + " must be an array"};
    const Eigen::Matrix3d L = M.topLeftCorner<3, 3>();
    const Eigen::Matrix3d N = L.inverse().transpose();
    for (size_t i = 0; i < list.ArrayLen(); ++i) {
      const tinygltf::Value& s = list.Get(static_cast<int>(i));
      const std::string where = what + "[" + std::to_string(i) + "]";
      auto vec3 = [&](const char* key, Eigen::Vector3d& v) -> Status {
        const tinygltf::Value& a = s.Get(key);
        if (!a.IsArray() || a.ArrayLen() != 3) return Error{where + ": \"" + key + "\" must be an array of 3 numbers"};
        for (int k = 0; k < 3; ++k) {
          if (!a.Get(k).IsNumber()) return Error{where + ": \"" + key + "\" must be an array of 3 numbers"};
          v[k] = a.Get(k).GetNumberAsDouble();
        }
        return Status::Ok();
      };
      if (!s.IsObject() || !s.Has("position")) return Error{where + ": needs a \"position\""};
      Eigen::Vector3d p, nrm = Eigen::Vector3d::UnitZ();
      if (Status st = vec3("position", p); !st) return st;
      if (s.Has("normal"))
        if (Status st = vec3("normal", nrm); !st) return st;
      CorrelationSite site;
      site.position = ((L * p + M.topRightCorner<3, 1>()) * scale_).cast<float>();
      site.normal = (N * nrm).cast<float>();
      if (s.Has("name") && s.Get("name").IsString()) site.name = s.Get("name").Get<std::string>();
      if (Status st = detail::check_site(site, where); !st) return st;
      sites_.push_back(std::move(site));
    }
    return Status::Ok();
  }

  Result<Image<Rgba8>> decode_image(int index) const {
    const tinygltf::Image& im = gm_.images[index];
    const std::string what = path_ + ": image " + std::to_string(index) +
                             (im.uri.empty() || im.uri.size() > 64 ? "" : " ('" + im.uri + "')");
    const size_t bpc = im.bits == 16 ? 2 : 1;
    if (im.width <= 0 || im.height <= 0 || im.component < 1 || im.component > 4 ||
        im.image.size() != static_cast<size_t>(im.width) * im.height * im.component * bpc)
      return Error{what + " could not be loaded (missing file or data stb_image cannot decode)"};
    Image<Rgba8> out(im.width, im.height);
    const size_t npx = static_cast<size_t>(im.width) * im.height;
    for (size_t i = 0; i < npx; ++i) {
      uint8_t c[4] = {0, 0, 0, 255};
      for (int k = 0; k < im.component; ++k) c[k] = im.image[(i * im.component + k) * bpc + (bpc - 1)];  // high byte
      if (im.component <= 2)
        out.data[i] = Rgba8{c[0], c[0], c[0], im.component == 2 ? c[1] : uint8_t{255}};
      else
        out.data[i] = Rgba8{c[0], c[1], c[2], c[3]};
    }
    return out;
  }

  static Eigen::Vector4d sample_linear(const Image<Rgba8>& t, const Eigen::Vector2f& uv) {
    auto wrap = [](float v, int size) {
      const double f = v - std::floor(v);
      return std::clamp(static_cast<int>(f * size), 0, size - 1);
    };
    const Rgba8 c = t.at(wrap(uv.x(), t.width), wrap(uv.y(), t.height));
    return {detail::srgb8_to_linear(c.r), detail::srgb8_to_linear(c.g), detail::srgb8_to_linear(c.b), c.a / 255.0};
  }

  /// One Model from all parts. Base colours that differ between parts (and textures other than the main one)
  /// are baked into per-vertex colours; see model_io.hpp for the colour rules.
  Status merge(Model& m) {
    std::map<int, size_t> tris_per_image;
    bool uniform = true, any_color0 = false, any_material = false;
    for (const Part& p : parts_) {
      if (p.material.image >= 0) tris_per_image[p.material.image] += p.indices.size();
      uniform = uniform && p.material.factor == parts_[0].material.factor;
      any_color0 = any_color0 || !p.color0.empty();
      any_material = any_material || p.material.explicit_material;
    }
    int main_image = -1;
    size_t best = 0;
    for (auto [img, t] : tris_per_image) {
      if (t > best) {
        best = t;
        main_image = img;
      }
    }
    bool all_main = true;
    std::map<int, Image<Rgba8>> images;
    for (const Part& p : parts_) {
      all_main = all_main && p.material.image == main_image;
      if (p.material.image >= 0 && !images.count(p.material.image)) {
        Result<Image<Rgba8>> img = decode_image(p.material.image);
        if (!img) return img.error();
        if (p.material.opaque)
          for (Rgba8& px : img->data) px.a = 255;
        images.emplace(p.material.image, std::move(*img));
      }
    }
    bool other_textures = false;
    for (const Part& p : parts_)
      other_textures = other_textures || (p.material.image >= 0 && p.material.image != main_image);
    const bool vertex_colors = any_color0 || !uniform || other_textures;

    m.has_base_color = any_material;
    const Eigen::Vector4d f0 = uniform ? parts_[0].material.factor : Eigen::Vector4d::Ones();
    m.base_color = Rgba8{detail::linear_to_srgb8(f0[0]), detail::linear_to_srgb8(f0[1]), detail::linear_to_srgb8(f0[2]),
                         detail::unorm_to_u8(f0[3])};
    // Parts without the main texture map to two white rows appended below it.
    int tex_h = 0;
    if (main_image >= 0) {
      m.texture = images.at(main_image);
      tex_h = m.texture.height;
      if (!all_main) {
        m.texture.height += 2;
        m.texture.data.resize(static_cast<size_t>(m.texture.width) * m.texture.height, Rgba8{255, 255, 255, 255});
      }
    }
    const Eigen::Vector2f white_uv(0.5f, static_cast<float>((tex_h + 1.5) / (tex_h + 2.0)));
    for (const Part& p : parts_) {
      const uint32_t base = static_cast<uint32_t>(m.positions.size());
      const size_t n = p.positions.size();
      m.positions.insert(m.positions.end(), p.positions.begin(), p.positions.end());
      if (p.normals.size() == n)
        m.normals.insert(m.normals.end(), p.normals.begin(), p.normals.end());
      else
        m.normals.resize(m.positions.size(), Eigen::Vector3f::Zero());  // computed by finalize_model
      for (uint32_t i : p.indices) m.indices.push_back(base + i);
      if (main_image >= 0) {
        for (size_t i = 0; i < n; ++i) {
          if (p.material.image == main_image) {
            Eigen::Vector2f uv = p.uvs[i];
            if (!all_main) uv.y() *= static_cast<float>(tex_h) / static_cast<float>(tex_h + 2);
            m.uvs.push_back(uv);
          } else {
            m.uvs.push_back(white_uv);
          }
        }
      }
      if (!vertex_colors) continue;
      for (size_t i = 0; i < n; ++i) {
        Eigen::Vector4d c = p.color0.empty() ? Eigen::Vector4d::Ones() : p.color0[i];
        if (!uniform) c = c.cwiseProduct(p.material.factor);
        if (p.material.image >= 0 && p.material.image != main_image)
          c = c.cwiseProduct(sample_linear(images.at(p.material.image), p.uvs[i]));
        m.colors.push_back(Rgba8{detail::linear_to_srgb8(c[0]), detail::linear_to_srgb8(c[1]),
                                 detail::linear_to_srgb8(c[2]), detail::unorm_to_u8(c[3])});
      }
    }
    m.sites = std::move(sites_);
    return Status::Ok();
  }

  const tinygltf::Model& gm_;
  const std::string& path_;
  const ModelLoadOptions& opt_;
  double scale_;
  std::vector<Part> parts_;
  std::vector<CorrelationSite> sites_;
  std::set<int> seen_meshes_;
  size_t vertex_total_ = 0, triangle_total_ = 0, visits_ = 0;
};

Result<Model> build_model(const tinygltf::Model& gm, const std::string& name, const ModelLoadOptions& options) {
  Model m;
  detail::set_identity(m, name, options);
  m.kind = ModelKind::Mesh;
  try {
    if (Status s = GltfBuilder(gm, name, options).build(m); !s) return s.error();
  } catch (const std::exception& e) {
    return Error{name + ": " + e.what()};
  }
  if (Status s = finalize_model(m, name); !s) return s.error();
  return m;
}

Result<Model> load_gltf_impl(const std::string& path, const ModelLoadOptions& options) {
  Result<std::string> bytes = detail::read_file_bytes(path, options.max_file_bytes);
  if (!bytes) return bytes.error();
  tinygltf::Model gm;
  const std::string dir = detail::directory_of(path);
  if (Status s = detail::parse_gltf(*bytes, path, dir, options.external_files, options, gm, false); !s)
    return s.error();
  return build_model(gm, path, options);
}

}  // namespace

Result<Model> load_gltf(const std::string& path, const ModelLoadOptions& options) {
  return detail::guarded(path, [&] { return load_gltf_impl(path, options); });
}

namespace detail {
Result<Model> load_gltf_bytes(const std::string& bytes, const std::string& name, const ModelLoadOptions& options) {
  return guarded(name, [&]() -> Result<Model> {
    if (bytes.size() > options.max_file_bytes)
      return Error{name + ": file is " + std::to_string(bytes.size()) + " bytes, more than the limit of " +
                   std::to_string(options.max_file_bytes)};
    tinygltf::Model gm;
    if (Status s = detail::parse_gltf(bytes, name, "", ExternalFiles::None, options, gm, false); !s) return s.error();
    return build_model(gm, name, options);
  });
}
}  // namespace detail

Result<std::vector<GltfNodeInfo>> read_gltf_nodes(const std::string& path) {
  return detail::guarded(path, [&]() -> Result<std::vector<GltfNodeInfo>> {
    const ModelLoadOptions options;
    Result<std::string> bytes = detail::read_file_bytes(path, options.max_file_bytes);
    if (!bytes) return bytes.error();
    tinygltf::Model gm;
    const std::string dir = detail::directory_of(path);
    if (Status s = detail::parse_gltf(*bytes, path, dir, options.external_files, options, gm, true); !s)
      return s.error();
    std::vector<int> roots;
    const int scene = gm.defaultScene >= 0 ? gm.defaultScene : 0;
    if (scene < static_cast<int>(gm.scenes.size())) roots = gm.scenes[scene].nodes;
    std::vector<GltfNodeInfo> out;
    std::vector<std::pair<int, Eigen::Matrix4d>> stack;
    for (auto it = roots.rbegin(); it != roots.rend(); ++it) stack.emplace_back(*it, Eigen::Matrix4d::Identity());
    while (!stack.empty()) {
      auto [idx, parent] = stack.back();
      stack.pop_back();
      if (idx < 0 || idx >= static_cast<int>(gm.nodes.size()))
        return Error{path + ": scene names node " + std::to_string(idx) + ", which does not exist"};
      if (out.size() > 100000) return Error{path + ": more than 100000 node instances (a cycle?)"};
      const tinygltf::Node& n = gm.nodes[idx];
      GltfNodeInfo info;
      info.index = idx;
      info.name = n.name;
      info.mesh = n.mesh;
      info.camera = n.camera;
      info.global = parent * GltfBuilder::local_transform(n);
      info.extras_json = n.extras_json_string;
      for (auto c = n.children.rbegin(); c != n.children.rend(); ++c) stack.emplace_back(*c, info.global);
      out.push_back(std::move(info));
    }
    return out;
  });
}

}  // namespace hvs
