// glTF / GLB parsing behind the file-access rules (core/gltf_parse.hpp).
//
// This translation unit also compiles tinygltf and stb_image / stb_image_write for the whole program, so
// other targets that link hvs::core may include <tiny_gltf.h> (without TINYGLTF_IMPLEMENTATION) and use
// tinygltf's reader and writer. The declarations come first (through gltf_parse.hpp); the second include
// below then only adds the implementation.
#include "core/gltf_parse.hpp"

#define TINYGLTF_IMPLEMENTATION
#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <tiny_gltf.h>

#include <cstdint>
#include <cstring>
#include <nlohmann/json.hpp>
#include <set>
#include <string_view>
#include <vector>

#include "core/loader_util.hpp"

namespace hvs::detail {
namespace {

/// Required extensions we can honour: quantized attributes are plain normalized/integer accessors to us.
const std::set<std::string> kSupportedRequired = {"KHR_mesh_quantization"};

/// The glTF JSON of a .gltf or .glb file, parsed once before tinygltf sees it (which may fail on e.g. Draco data
/// first, or open external files): null when it does not parse (tinygltf then reports why).
nlohmann::json raw_json(const std::string& bytes) {
  std::string_view json(bytes);
  if (bytes.size() >= 20 && bytes.compare(0, 4, "glTF") == 0) {  // GLB: header, then the JSON chunk
    uint32_t len = 0, type = 0;
    std::memcpy(&len, bytes.data() + 12, 4);
    std::memcpy(&type, bytes.data() + 16, 4);
    if (type != 0x4E4F534Au || len > bytes.size() - 20) return nullptr;
    json = std::string_view(bytes).substr(20, len);
  }
  try {
    nlohmann::json doc = nlohmann::json::parse(json.begin(), json.end(), nullptr, false);
    if (doc.is_discarded()) return nullptr;
    return doc;
  } catch (const std::exception&) {
    return nullptr;
  }
}

/// extensionsRequired of the raw JSON.
std::vector<std::string> required_extensions(const nlohmann::json& doc) {
  std::vector<std::string> out;
  if (doc.is_object() && doc.contains("extensionsRequired") && doc["extensionsRequired"].is_array())
    for (const auto& e : doc["extensionsRequired"])
      if (e.is_string()) out.push_back(e.get<std::string>());
  return out;
}

/// Every buffers[i].uri and images[i].uri against the rules of core/file_access.hpp, before tinygltf opens
/// anything: a data: URI tinygltf decodes is always fine; with ExternalFiles::None nothing else is; with SameFolder a
/// relative name (percent-decoded as tinygltf decodes it) that stays inside `dir`. The error names the field.
Status check_uris(const nlohmann::json& doc, const std::string& name, const std::string& dir, ExternalFiles mode) {
  if (!doc.is_object()) return Status::Ok();
  for (const char* array : {"buffers", "images"}) {
    if (!doc.contains(array) || !doc[array].is_array()) continue;
    const nlohmann::json& list = doc[array];
    for (size_t i = 0; i < list.size(); ++i) {
      if (!list[i].is_object() || !list[i].contains("uri") || !list[i]["uri"].is_string()) continue;
      const std::string uri = list[i]["uri"].get<std::string>();
      if (uri.empty() || tinygltf::IsDataURI(uri)) continue;
      const std::string field = name + ": " + array + "[" + std::to_string(i) + "].uri";
      if (uri.compare(0, 5, "data:") == 0)
        return Error{field + ": a data: URI of a media type the loader does not decode (it reads base64 data of "
                             "application/octet-stream, application/gltf-buffer, image/png, image/jpeg, image/bmp, "
                             "image/gif and text/plain)"};
      if (mode == ExternalFiles::None)
        return Error{field + ": names an external file; a model sent to the server must be self-contained "
                             "(every buffer and image in the GLB binary chunk or in a data: URI)"};
      Result<std::string> target = confined_path(dir, percent_decode(uri));
      if (!target) return Error{field + ": " + target.message()};
    }
  }
  return Status::Ok();
}

/// What the image loader and the file callbacks below need while tinygltf parses.
struct LoadContext {
  const ModelLoadOptions* options = nullptr;
  const tinygltf::Model* model = nullptr;  ///< the model being filled: its buffers are parsed before its images
  std::string base_dir;                    ///< the referring file's folder as tinygltf joins it ("" from memory)
  ExternalFiles external = ExternalFiles::SameFolder;
};

/// tinygltf's image loader behind two checks. (1) An image stored in a bufferView: tinygltf 2.7 hands the view's
/// bytes over without checking that the view lies inside its buffer (found by fuzz_gltf: a heap-buffer-overflow
/// in stb_image), so the bounds are checked here. (2) The size on the image header: stb_image would allocate
/// width x height x channels before it finds out that a tiny file holds no such image.
bool load_bounded_image(tinygltf::Image* image, const int index, std::string* err, std::string* warn, int req_w,
                        int req_h, const unsigned char* bytes, int size, void* user) {
  const LoadContext& ctx = *static_cast<const LoadContext*>(user);
  if (image->bufferView >= 0) {  // tinygltf has checked that the view and its buffer exist
    const tinygltf::BufferView& bv = ctx.model->bufferViews[static_cast<size_t>(image->bufferView)];
    const size_t have = ctx.model->buffers[static_cast<size_t>(bv.buffer)].data.size();
    if (bv.byteOffset > have || bv.byteLength > have - bv.byteOffset || size < 0) {
      if (err)
        *err += "image " + std::to_string(index) + ": bufferView " + std::to_string(image->bufferView) + " (offset " +
                std::to_string(bv.byteOffset) + ", length " + std::to_string(bv.byteLength) +
                ") is out of bounds of buffer " + std::to_string(bv.buffer) + " (" + std::to_string(have) + " bytes)";
      return false;
    }
  }
  const uint64_t max_pixels = ctx.options->max_texture_pixels;
  int w = 0, h = 0, comp = 0;
  if (stbi_info_from_memory(bytes, size, &w, &h, &comp) &&
      static_cast<uint64_t>(w) * static_cast<uint64_t>(h) > max_pixels) {
    if (err)
      *err += "image " + std::to_string(index) + " is " + std::to_string(w) + "x" + std::to_string(h) +
              ", more than the limit of " + std::to_string(max_pixels) + " pixels (ModelLoadOptions::max_texture_pixels)";
    return false;
  }
  return tinygltf::LoadImageData(image, index, err, warn, req_w, req_h, bytes, size, nullptr);
}

/// tinygltf looks for an external file at JoinPath(base_dir, uri) and then at JoinPath(".", uri), the process's
/// working folder. Only the first is ours: the name relative to base_dir, which the SameFolder rules then judge.
/// (check_uris has refused every uri these would refuse, with the field's name; this is the second lock.)
bool relative_to_base(const LoadContext& ctx, const std::string& path, std::string& rel) {
  if (ctx.external != ExternalFiles::SameFolder || ctx.base_dir.empty()) return false;
  const std::string prefix = ctx.base_dir.back() == '/' ? ctx.base_dir : ctx.base_dir + "/";
  if (path.compare(0, prefix.size(), prefix) != 0) return false;
  rel = path.substr(prefix.size());
  return true;
}

bool confined_file_exists(const std::string& path, void* user) {
  const LoadContext& ctx = *static_cast<const LoadContext*>(user);
  std::string rel;
  return relative_to_base(ctx, path, rel) && confined_path(ctx.base_dir, rel).ok();
}

std::string no_expansion(const std::string& path, void*) { return path; }

/// External buffers and images are read inside the model's folder with the same size bound as the file itself.
bool read_confined(std::vector<unsigned char>* out, std::string* err, const std::string& path, void* user) {
  const LoadContext& ctx = *static_cast<const LoadContext*>(user);
  std::string rel;
  if (!relative_to_base(ctx, path, rel)) {
    if (err) *err += "external files are not read here\n";
    return false;
  }
  Result<std::string> bytes = read_confined_file(ctx.base_dir, rel, ctx.options->max_file_bytes);
  if (!bytes) {
    if (err) *err += bytes.message() + "\n";
    return false;
  }
  out->assign(bytes->begin(), bytes->end());
  return true;
}

bool refuse_write(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err += "the loader writes no files\n";
  return false;
}

}  // namespace

Status parse_gltf(const std::string& bytes, const std::string& name, const std::string& base_dir,
                  ExternalFiles external, const ModelLoadOptions& options, tinygltf::Model& gm, bool keep_extras_json) {
  const nlohmann::json doc = raw_json(bytes);
  for (const std::string& ext : required_extensions(doc))
    if (!kSupportedRequired.count(ext)) return Error{name + ": extension " + ext + " is required but not supported"};
  if (Status s = check_uris(doc, name, base_dir, external); !s) return s;
  std::string err, warn;
  bool ok = false;
  try {
    tinygltf::TinyGLTF loader;
    loader.SetStoreOriginalJSONForExtrasAndExtensions(keep_extras_json);
    LoadContext ctx{&options, &gm, base_dir, external};
    loader.SetImageLoader(load_bounded_image, &ctx);
    loader.SetFsCallbacks({&confined_file_exists, &no_expansion, &read_confined, &refuse_write, &ctx});
    if (bytes.size() >= 4 && bytes.compare(0, 4, "glTF") == 0)
      ok = loader.LoadBinaryFromMemory(&gm, &err, &warn, reinterpret_cast<const unsigned char*>(bytes.data()),
                                       static_cast<unsigned int>(bytes.size()), base_dir);
    else
      ok = loader.LoadASCIIFromString(&gm, &err, &warn, bytes.data(), static_cast<unsigned int>(bytes.size()),
                                      base_dir);
  } catch (const std::exception& e) {
    return Error{name + ": cannot parse glTF (" + std::string(e.what()) + ")"};
  } catch (...) {
    return Error{name + ": cannot parse glTF (unknown exception)"};
  }
  if (!ok) {
    while (!err.empty() && (err.back() == '\n' || err.back() == ' ')) err.pop_back();
    if (!base_dir.empty() && base_dir != ".")  // tinygltf's messages join the folder to the uri: keep the uri only
      for (size_t at; (at = err.find(base_dir + "/")) != std::string::npos;) err.erase(at, base_dir.size() + 1);
    return Error{name + ": cannot parse glTF: " + (err.empty() ? std::string("unknown error") : err)};
  }
  for (const std::string& ext : gm.extensionsRequired)
    if (!kSupportedRequired.count(ext)) return Error{name + ": extension " + ext + " is required but not supported"};
  return {};
}

}  // namespace hvs::detail
