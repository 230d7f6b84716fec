#pragma once
// The one naming of model files, used by BOP datasets' models/ folders and by the server's models folder:
// obj_XXXXXX.ply (BOP: millimetres) and obj_XXXXXX.glb / obj_XXXXXX.gltf (glTF: metres), XXXXXX the obj_id.
#include <optional>
#include <set>
#include <string>

#include "core/model_io.hpp"

namespace hvs {

enum class ModelFormat { Ply, Glb, Gltf };

const char* model_format_name(ModelFormat f);  ///< "ply", "glb", "gltf" (also the file extension)
/// "ply" / "glb" / "gltf" (case as given; a leading dot is allowed); nullopt for anything else.
std::optional<ModelFormat> model_format_of(const std::string& name);
/// The unit of the file's coordinates: PLY files are BOP models in millimetres, glTF is in metres.
LengthUnit model_file_units(ModelFormat f);

std::string model_file_stem(int obj_id);                         ///< "obj_000005": also the service's class_id
std::string model_file_name(int obj_id, ModelFormat f);          ///< "obj_000005.ply"

struct ModelFileName {
  int obj_id = 0;
  ModelFormat format = ModelFormat::Ply;
};
/// "obj_000005.ply" -> {5, Ply}; nullopt for any other name (other stems, extensions, upper case).
std::optional<ModelFileName> parse_model_file_name(const std::string& file_name);

/// The model file of obj_id in `dir`: the first of .ply, .glb, .gltf that exists; nullopt when none does.
std::optional<std::string> find_model_file(const std::string& dir, int obj_id);
/// The obj_id of every model file in `dir`, ascending (empty when the folder does not exist).
std::set<int> model_ids_in(const std::string& dir);

/// Loads a model file as its name says: Model::id = obj_id, name = its stem, units by its format. `options`
/// give the limits (its id, name and units are replaced).
Result<Model> load_model_file(const std::string& path, int obj_id, ModelLoadOptions options = {});
/// The same for the bytes of such a file sent over the network (load_model_bytes: self-contained, errors
/// name `name`).
Result<Model> load_model_file_bytes(const std::string& bytes, ModelFormat format, int obj_id, const std::string& name,
                                    ModelLoadOptions options = {});

}  // namespace hvs
