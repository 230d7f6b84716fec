// load_model dispatch and the helpers the loaders share (core/loader_util.hpp).
#include "core/model_io.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <system_error>

#include "core/loader_util.hpp"

namespace hvs {
namespace detail {
namespace fs = std::filesystem;

std::string file_stem(const std::string& path) { return fs::path(path).stem().string(); }

std::string directory_of(const std::string& path) {
  const fs::path parent = fs::path(path).parent_path();
  return parent.empty() ? std::string(".") : parent.string();
}

std::string lower_extension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

uint8_t linear_to_srgb8(double c) {
  if (!(c > 0)) return 0;  // also NaN
  if (c >= 1) return 255;
  const double s = c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
  return static_cast<uint8_t>(std::lround(std::clamp(s, 0.0, 1.0) * 255.0));
}

double srgb8_to_linear(uint8_t v) {
  const double s = v / 255.0;
  return s <= 0.04045 ? s / 12.92 : std::pow((s + 0.055) / 1.055, 2.4);
}

uint8_t unorm_to_u8(double v) {
  if (!(v > 0)) return 0;
  if (v >= 1) return 255;
  return static_cast<uint8_t>(std::lround(v * 255.0));
}

Status check_site(CorrelationSite& site, const std::string& what) {
  if (!site.position.allFinite()) return Error{what + ": position is not finite"};
  const float len = site.normal.allFinite() ? site.normal.norm() : 0.f;
  if (!(len > 1e-12f)) return Error{what + ": normal is zero or not finite"};
  site.normal /= len;
  return Status::Ok();
}

Result<std::vector<CorrelationSite>> read_sites_sidecar(const std::string& model_path, double scale) {
  const std::string path = model_path + ".sites.json";
  std::vector<CorrelationSite> sites;
  if (!file_exists(path)) return sites;
  Result<std::string> bytes = read_file_bytes(path, uint64_t{1} << 28);
  if (!bytes) return bytes.error();
  try {
    const nlohmann::json doc = nlohmann::json::parse(*bytes);
    const nlohmann::json* list = &doc;
    if (doc.is_object()) {
      if (!doc.contains("sites")) return Error{path + ": expected an object with a \"sites\" array"};
      list = &doc.at("sites");
    }
    if (!list->is_array()) return Error{path + ": \"sites\" must be an array"};
    for (size_t i = 0; i < list->size(); ++i) {
      const nlohmann::json& js = (*list)[i];
      const std::string what = path + ": site " + std::to_string(i);
      auto vec3 = [&](const char* key, Eigen::Vector3f& out) -> Status {
        const nlohmann::json& a = js.at(key);
        if (!a.is_array() || a.size() != 3 || !a[0].is_number() || !a[1].is_number() || !a[2].is_number())
          return Error{what + ": \"" + key + "\" must be an array of 3 numbers"};
        out = Eigen::Vector3f(a[0].get<float>(), a[1].get<float>(), a[2].get<float>());
        return Status::Ok();
      };
      if (!js.is_object() || !js.contains("position")) return Error{what + ": needs a \"position\""};
      CorrelationSite site;
      if (Status s = vec3("position", site.position); !s) return s.error();
      site.position *= static_cast<float>(scale);
      if (js.contains("normal"))
        if (Status s = vec3("normal", site.normal); !s) return s.error();
      if (js.contains("name")) {
        if (!js.at("name").is_string()) return Error{what + ": \"name\" must be a string"};
        site.name = js.at("name").get<std::string>();
      }
      if (Status s = check_site(site, what); !s) return s.error();
      sites.push_back(std::move(site));
    }
  } catch (const std::exception& e) {
    return Error{path + ": invalid JSON (" + e.what() + ")"};
  }
  return sites;
}

void split_corner_uvs(Model& m, const std::vector<float>& corner_uv) {
  // variants[v]: the (uv, new vertex) pairs made so far from old vertex v.
  std::vector<std::vector<std::pair<Eigen::Vector2f, uint32_t>>> variants(m.positions.size());
  std::vector<Eigen::Vector3f> positions, normals;
  std::vector<Rgba8> colors;
  std::vector<Eigen::Vector2f> uvs;
  for (size_t c = 0; c < m.indices.size(); ++c) {
    const uint32_t v = m.indices[c];
    const Eigen::Vector2f uv(corner_uv[2 * c], 1.0f - corner_uv[2 * c + 1]);
    auto& list = variants[v];
    auto it = std::find_if(list.begin(), list.end(), [&](const auto& e) { return e.first == uv; });
    if (it == list.end()) {
      positions.push_back(m.positions[v]);
      if (!m.normals.empty()) normals.push_back(m.normals[v]);
      if (!m.colors.empty()) colors.push_back(m.colors[v]);
      uvs.push_back(uv);
      list.emplace_back(uv, static_cast<uint32_t>(positions.size() - 1));
      it = list.end() - 1;
    }
    m.indices[c] = it->second;
  }
  m.positions = std::move(positions);
  m.normals = std::move(normals);
  m.colors = std::move(colors);
  m.uvs = std::move(uvs);
}

void set_identity(Model& model, const std::string& path, const ModelLoadOptions& options) {
  model.id = options.id;
  model.name = options.name.empty() ? file_stem(path) : options.name;
  model.source_path = path;
}

}  // namespace detail

Result<Model> load_model(const std::string& path, const ModelLoadOptions& options) {
  const std::string ext = detail::lower_extension(path);
  if (ext == ".gltf" || ext == ".glb") return load_gltf(path, options);
  if (ext == ".ply") return load_ply(path, options);
  if (ext == ".pcd") return load_pcd(path, options);
  return Error{path + ": unknown model format '" + ext + "' (expected .gltf, .glb, .ply or .pcd)"};
}

Result<Model> load_model_bytes(const std::string& bytes, const std::string& format, const std::string& name,
                               const ModelLoadOptions& options) {
  ModelLoadOptions o = options;
  o.external_files = ExternalFiles::None;
  if (format == "glb" || format == "gltf") return detail::load_gltf_bytes(bytes, name, o);
  if (format == "ply") return detail::load_ply_bytes(bytes, name, o);
  return Error{name + ": unknown model format '" + format + "' (expected glb, gltf or ply)"};
}

}  // namespace hvs
