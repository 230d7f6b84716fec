#pragma once
// Internal to core/: bounds-checked reading of glTF accessors (tinygltf stays inside core's .cpp files).
#include <tiny_gltf.h>

#include <cstdint>
#include <string>
#include <vector>

#include "core/result.hpp"

namespace hvs::detail {

struct AccessorData {
  std::vector<double> values;  ///< count * components numbers; normalized integers mapped to [0,1] / [-1,1]
  int components = 0;
  size_t count = 0;
};

/// Reads accessor `index` (dense, sparse, or without bufferView = zeros), checking every index and byte
/// range against the buffers ourselves, and that float values are finite. Errors start with `what`.
Result<AccessorData> read_accessor(const tinygltf::Model& gm, int index, const std::string& what, size_t max_count);

/// Reads a SCALAR unsigned index accessor.
Result<std::vector<uint32_t>> read_index_accessor(const tinygltf::Model& gm, int index, const std::string& what,
                                                  size_t max_count);

}  // namespace hvs::detail
