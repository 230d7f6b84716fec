#include "core/model_files.hpp"

#include <cstdio>
#include <filesystem>
#include <system_error>

namespace hvs {
namespace fs = std::filesystem;

const char* model_format_name(ModelFormat f) {
  switch (f) {
    case ModelFormat::Ply: return "ply";
    case ModelFormat::Glb: return "glb";
    case ModelFormat::Gltf: return "gltf";
  }
  return "ply";
}

std::optional<ModelFormat> model_format_of(const std::string& name) {
  const std::string n = !name.empty() && name.front() == '.' ? name.substr(1) : name;
  if (n == "ply") return ModelFormat::Ply;
  if (n == "glb") return ModelFormat::Glb;
  if (n == "gltf") return ModelFormat::Gltf;
  return std::nullopt;
}

LengthUnit model_file_units(ModelFormat f) { return f == ModelFormat::Ply ? LengthUnit::Millimetre : LengthUnit::Metre; }

std::string model_file_stem(int obj_id) {
  char b[32];
  std::snprintf(b, sizeof b, "obj_%06d", obj_id);
  return b;
}

std::string model_file_name(int obj_id, ModelFormat f) { return model_file_stem(obj_id) + "." + model_format_name(f); }

std::optional<ModelFileName> parse_model_file_name(const std::string& file_name) {
  const size_t dot = file_name.rfind('.');
  if (dot == std::string::npos) return std::nullopt;
  const auto format = model_format_of(file_name.substr(dot + 1));
  if (!format) return std::nullopt;
  int id = -1;
  char tail = 0;
  if (dot != 10 || std::sscanf(file_name.c_str(), "obj_%6d%c", &id, &tail) != 2 || tail != '.' || id < 0)
    return std::nullopt;
  if (model_file_stem(id) != file_name.substr(0, dot)) return std::nullopt;  // "obj_+00005", "obj_ 00005"
  return ModelFileName{id, *format};
}

std::optional<std::string> find_model_file(const std::string& dir, int obj_id) {
  std::error_code ec;
  for (ModelFormat f : {ModelFormat::Ply, ModelFormat::Glb, ModelFormat::Gltf}) {
    const fs::path p = fs::path(dir) / model_file_name(obj_id, f);
    if (fs::exists(p, ec)) return p.string();
  }
  return std::nullopt;
}

std::set<int> model_ids_in(const std::string& dir) {
  std::set<int> ids;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (auto n = parse_model_file_name(e.path().filename().string())) ids.insert(n->obj_id);
  return ids;
}

namespace {
void name_options(ModelLoadOptions& o, int obj_id, ModelFormat f) {
  o.id = obj_id;
  o.name = model_file_stem(obj_id);
  o.units = model_file_units(f);
}
}  // namespace

Result<Model> load_model_file(const std::string& path, int obj_id, ModelLoadOptions options) {
  const auto format = model_format_of(fs::path(path).extension().string());
  if (!format) return Error{path + ": not a model file (expected .ply, .glb or .gltf)", ErrorCode::InvalidArgument};
  name_options(options, obj_id, *format);
  return *format == ModelFormat::Ply ? load_ply(path, options) : load_gltf(path, options);
}

Result<Model> load_model_file_bytes(const std::string& bytes, ModelFormat format, int obj_id, const std::string& name,
                                    ModelLoadOptions options) {
  name_options(options, obj_id, format);
  return load_model_bytes(bytes, model_format_name(format), name, options);
}

}  // namespace hvs
