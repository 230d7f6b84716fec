#include "core/gltf_accessor.hpp"

#include <cmath>
#include <cstring>
#include <sstream>

namespace hvs::detail {
namespace {

int component_size(int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    default: return 0;
  }
}

int component_count(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    default: return 0;  // matrices are not vertex data we use
  }
}

/// One component as a number; normalized integers per the glTF 2.0 spec (3.11).
double decode(int type, bool normalized, const uint8_t* p) {
  auto get = [p](auto v) {
    std::memcpy(&v, p, sizeof(v));
    return v;
  };
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const double v = get(int8_t{});
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
      const double v = get(uint8_t{});
      return normalized ? v / 255.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      const double v = get(int16_t{});
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      const double v = get(uint16_t{});
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_INT: return get(int32_t{});
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: return get(uint32_t{});
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return get(float{});
    default: return 0;
  }
}

/// Start of `count` elements of `elem` bytes every `stride` bytes at `offset` in buffer view `view`, all in bounds.
Result<const uint8_t*> view_range(const tinygltf::Model& gm, int view, uint64_t offset, uint64_t elem, uint64_t stride,
                                  uint64_t count, const std::string& what) {
  if (view < 0 || static_cast<size_t>(view) >= gm.bufferViews.size())
    return Error{what + ": bufferView " + std::to_string(view) + " does not exist"};
  const tinygltf::BufferView& bv = gm.bufferViews[view];
  if (bv.buffer < 0 || static_cast<size_t>(bv.buffer) >= gm.buffers.size())
    return Error{what + ": bufferView " + std::to_string(view) + " names buffer " + std::to_string(bv.buffer) +
                 ", which does not exist"};
  const std::vector<unsigned char>& data = gm.buffers[bv.buffer].data;
  if (bv.byteOffset > data.size() || bv.byteLength > data.size() - bv.byteOffset) {
    std::ostringstream os;
    os << what << ": bufferView " << view << " (offset " << bv.byteOffset << ", length " << bv.byteLength
       << ") is out of bounds of buffer " << bv.buffer << " (" << data.size() << " bytes)";
    return Error{os.str()};
  }
  if (count == 0) return data.data() + bv.byteOffset;
  const uint64_t need = offset + (count - 1) * stride + elem;  // count < 2^32, stride <= 2^8: no overflow
  if (need > bv.byteLength) {
    std::ostringstream os;
    os << what << ": accessor data (offset " << offset << ", " << count << " elements, stride " << stride << ") needs "
       << need << " bytes, but bufferView " << view << " is out of bounds at " << bv.byteLength << " bytes";
    return Error{os.str()};
  }
  return data.data() + bv.byteOffset + offset;
}

}  // namespace

Result<AccessorData> read_accessor(const tinygltf::Model& gm, int index, const std::string& what, size_t max_count) {
  if (index < 0 || static_cast<size_t>(index) >= gm.accessors.size())
    return Error{what + ": accessor " + std::to_string(index) + " does not exist"};
  const tinygltf::Accessor& a = gm.accessors[index];
  const std::string where = what + " (accessor " + std::to_string(index) + ")";
  const int nc = component_count(a.type), cs = component_size(a.componentType);
  if (nc == 0 || cs == 0) return Error{where + ": unsupported accessor type or component type"};
  if (a.count > max_count || a.count > 0xffffffffu)
    return Error{where + ": " + std::to_string(a.count) + " elements, more than the limit of " +
                 std::to_string(max_count)};
  AccessorData out;
  out.components = nc;
  out.count = a.count;
  const uint64_t elem = static_cast<uint64_t>(nc) * cs;
  if (a.bufferView >= 0) {
    const tinygltf::BufferView& bv =
        a.bufferView < static_cast<int>(gm.bufferViews.size()) ? gm.bufferViews[a.bufferView] : tinygltf::BufferView{};
    const uint64_t stride = bv.byteStride ? bv.byteStride : elem;
    if (stride < elem) return Error{where + ": byteStride " + std::to_string(stride) + " is smaller than an element"};
    // Bounds first, so a count the buffers cannot hold allocates nothing.
    Result<const uint8_t*> base = view_range(gm, a.bufferView, a.byteOffset, elem, stride, a.count, where);
    if (!base) return base.error();
    out.values.assign(a.count * nc, 0.0);
    for (size_t i = 0; i < a.count; ++i)
      for (int c = 0; c < nc; ++c)
        out.values[i * nc + c] = decode(a.componentType, a.normalized, *base + i * stride + c * cs);
  }
  out.values.resize(a.count * nc, 0.0);  // no bufferView: zeros (glTF 2.0, 3.6.2.3)
  if (a.sparse.isSparse) {
    const auto& sp = a.sparse;
    const int it = sp.indices.componentType;
    const int ics = component_size(it);
    const bool unsigned_index = it == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                                it == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ||
                                it == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    if (sp.count < 0 || static_cast<size_t>(sp.count) > a.count || !unsigned_index)
      return Error{where + ": invalid sparse accessor"};
    Result<const uint8_t*> idx =
        view_range(gm, sp.indices.bufferView, static_cast<uint64_t>(std::max(0, sp.indices.byteOffset)), ics, ics,
                   sp.count, where + " sparse indices");
    if (!idx) return idx.error();
    Result<const uint8_t*> val =
        view_range(gm, sp.values.bufferView, static_cast<uint64_t>(std::max(0, sp.values.byteOffset)), elem, elem,
                   sp.count, where + " sparse values");
    if (!val) return val.error();
    for (int s = 0; s < sp.count; ++s) {
      const double target = decode(sp.indices.componentType, false, *idx + static_cast<size_t>(s) * ics);
      if (!(target >= 0) || target >= static_cast<double>(a.count))
        return Error{where + ": sparse index " + std::to_string(static_cast<long long>(target)) + " is out of range"};
      for (int c = 0; c < nc; ++c)
        out.values[static_cast<size_t>(target) * nc + c] =
            decode(a.componentType, a.normalized, *val + s * elem + c * cs);
    }
  }
  for (size_t i = 0; i < out.values.size(); ++i) {
    if (!std::isfinite(out.values[i])) {
      std::ostringstream os;
      os << where << ": element " << i / nc << " contains a non-finite value (" << out.values[i] << ")";
      return Error{os.str()};
    }
  }
  return out;
}

Result<std::vector<uint32_t>> read_index_accessor(const tinygltf::Model& gm, int index, const std::string& what,
                                                  size_t max_count) {
  if (index >= 0 && static_cast<size_t>(index) < gm.accessors.size()) {
    const tinygltf::Accessor& a = gm.accessors[index];
    const int t = a.componentType;
    if (a.type != TINYGLTF_TYPE_SCALAR || a.normalized ||
        (t != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && t != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
         t != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT))
      return Error{what + " (accessor " + std::to_string(index) + "): indices must be unsigned SCALAR integers"};
  }
  Result<AccessorData> d = read_accessor(gm, index, what, max_count);
  if (!d) return d.error();
  std::vector<uint32_t> out(d->values.size());
  for (size_t i = 0; i < out.size(); ++i) out[i] = static_cast<uint32_t>(d->values[i]);
  return out;
}

}  // namespace hvs::detail
