#pragma once
// Internal to core/: glTF and GLB bytes parsed by tinygltf behind the project's own checks, for the loader
// (core/gltf_loader.cpp) and the node reader. Before tinygltf sees the bytes: the required extensions, and every
// buffers[i].uri and images[i].uri against the rules of core/file_access.hpp. While it parses: images bounded
// (a bufferView inside its buffer, at most ModelLoadOptions::max_texture_pixels), external files read only inside
// the model's folder and within the file size bound, no file written.
#include <tiny_gltf.h>

#include <string>

#include "core/file_access.hpp"
#include "core/model_io.hpp"
#include "core/result.hpp"

namespace hvs::detail {

/// Parses glTF or GLB bytes into `gm`. `name` stands for the file in errors; `base_dir` is its folder ("" for
/// bytes from the network); `external` says which external files may be read. `keep_extras_json` keeps each
/// node's extras as JSON text (read_gltf_nodes). The error names the file and the field.
Status parse_gltf(const std::string& bytes, const std::string& name, const std::string& base_dir,
                  ExternalFiles external, const ModelLoadOptions& options, tinygltf::Model& gm, bool keep_extras_json);

}  // namespace hvs::detail
