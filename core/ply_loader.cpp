// PLY reader (ASCII, binary little and big endian); written here, no third-party parser.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <optional>
#include <sstream>
#include <string_view>

#include "core/file_access.hpp"
#include "core/loader_util.hpp"
#include "core/model_io.hpp"

namespace hvs {
namespace {

enum class PType : uint8_t { I8, U8, I16, U16, I32, U32, F32, F64 };

std::optional<PType> parse_ptype(std::string_view s) {
  if (s == "char" || s == "int8") return PType::I8;
  if (s == "uchar" || s == "uint8") return PType::U8;
  if (s == "short" || s == "int16") return PType::I16;
  if (s == "ushort" || s == "uint16") return PType::U16;
  if (s == "int" || s == "int32") return PType::I32;
  if (s == "uint" || s == "uint32") return PType::U32;
  if (s == "float" || s == "float32") return PType::F32;
  if (s == "double" || s == "float64") return PType::F64;
  return std::nullopt;
}

size_t ptype_size(PType t) {
  switch (t) {
    case PType::I8:
    case PType::U8: return 1;
    case PType::I16:
    case PType::U16: return 2;
    case PType::I32:
    case PType::U32:
    case PType::F32: return 4;
    case PType::F64: return 8;
  }
  return 1;
}

bool is_float(PType t) { return t == PType::F32 || t == PType::F64; }

struct PlyProperty {
  std::string name;
  PType type = PType::F32;
  bool is_list = false;
  PType count_type = PType::U8;
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> props;
  int find(std::initializer_list<std::string_view> names) const {
    for (std::string_view n : names)
      for (size_t i = 0; i < props.size(); ++i)
        if (props[i].name == n) return static_cast<int>(i);
    return -1;
  }
};

enum class PlyFormat { Ascii, BinaryLE, BinaryBE };

struct PlyHeader {
  PlyFormat format = PlyFormat::Ascii;
  std::vector<PlyElement> elements;
  std::string texture_file;
  size_t data_offset = 0;
  int header_lines = 0;
};

std::vector<std::string_view> split_ws(std::string_view line) {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    size_t j = i;
    while (j < line.size() && !std::isspace(static_cast<unsigned char>(line[j]))) ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

Result<PlyHeader> parse_header(std::string_view bytes, const std::string& path) {
  auto fail = [&](const std::string& m) { return Error{path + ": " + m}; };
  if (bytes.substr(0, 3) != "ply" || bytes.size() < 4 || (bytes[3] != '\n' && bytes[3] != '\r'))
    return fail("not a PLY file (it does not start with the 'ply' magic line)");
  PlyHeader h;
  bool have_format = false;
  size_t pos = 0;
  while (true) {
    const size_t nl = bytes.find('\n', pos);
    if (nl == std::string_view::npos) return fail("file is truncated: the header has no 'end_header' line");
    std::string_view line = bytes.substr(pos, nl - pos);
    pos = nl + 1;
    ++h.header_lines;
    const std::vector<std::string_view> tok = split_ws(line);
    if (tok.empty()) continue;
    const std::string where = "header line " + std::to_string(h.header_lines) + ": ";
    if (tok[0] == "ply" || tok[0] == "obj_info") continue;
    if (tok[0] == "comment") {
      if (tok.size() >= 3 && tok[1] == "TextureFile") {
        const size_t at = line.find("TextureFile") + std::strlen("TextureFile");
        std::string_view name = line.substr(at);
        while (!name.empty() && std::isspace(static_cast<unsigned char>(name.front()))) name.remove_prefix(1);
        while (!name.empty() && std::isspace(static_cast<unsigned char>(name.back()))) name.remove_suffix(1);
        h.texture_file = std::string(name);
      }
      continue;
    }
    if (tok[0] == "format") {
      if (tok.size() < 2) return fail(where + "'format' needs a value");
      if (tok[1] == "ascii")
        h.format = PlyFormat::Ascii;
      else if (tok[1] == "binary_little_endian")
        h.format = PlyFormat::BinaryLE;
      else if (tok[1] == "binary_big_endian")
        h.format = PlyFormat::BinaryBE;
      else
        return fail(where + "unsupported PLY format '" + std::string(tok[1]) + "'");
      have_format = true;
    } else if (tok[0] == "element") {
      uint64_t count = 0;
      if (tok.size() != 3 || std::from_chars(tok[2].data(), tok[2].data() + tok[2].size(), count).ec != std::errc())
        return fail(where + "expected 'element <name> <count>' with a non-negative count");
      // A second vertex (or face) element would be read with the first one's property layout (found by fuzz_ply:
      // a heap-buffer-overflow in read_vertices).
      if (tok[1] == "vertex" || tok[1] == "face")
        for (const PlyElement& e : h.elements)
          if (e.name == tok[1]) return fail(where + "element '" + std::string(tok[1]) + "' is declared twice");
      h.elements.push_back({std::string(tok[1]), count, {}});
    } else if (tok[0] == "property") {
      if (h.elements.empty()) return fail(where + "property before any element");
      PlyProperty p;
      if (tok.size() == 5 && tok[1] == "list") {
        auto ct = parse_ptype(tok[2]), it = parse_ptype(tok[3]);
        if (!ct || !it || is_float(*ct)) return fail(where + "bad list property types '" + std::string(line) + "'");
        p.is_list = true;
        p.count_type = *ct;
        p.type = *it;
        p.name = std::string(tok[4]);
      } else if (tok.size() == 3) {
        auto t = parse_ptype(tok[1]);
        if (!t) return fail(where + "unknown property type '" + std::string(tok[1]) + "'");
        p.type = *t;
        p.name = std::string(tok[2]);
      } else {
        return fail(where + "malformed property line '" + std::string(line) + "'");
      }
      h.elements.back().props.push_back(std::move(p));
    } else if (tok[0] == "end_header") {
      break;
    } else {
      return fail(where + "unknown header keyword '" + std::string(tok[0]) + "'");
    }
  }
  if (!have_format) return fail("the header has no 'format' line");
  h.data_offset = pos;
  return h;
}

/// Reads the values of the data section one at a time, in ASCII or binary.
class Source {
 public:
  enum class Status { Ok, End, Bad };
  Source(std::string_view data, PlyFormat f, int first_line)
      : p_(data.data()), end_(data.data() + data.size()), format_(f), line_(first_line) {}

  Status read(PType t, double& out) {
    if (format_ == PlyFormat::Ascii) return read_ascii(out);
    const size_t n = ptype_size(t);
    if (static_cast<size_t>(end_ - p_) < n) return Status::End;
    char b[8];
    std::memcpy(b, p_, n);
    p_ += n;
    if (format_ == PlyFormat::BinaryBE) std::reverse(b, b + n);
    out = decode(t, b);
    return Status::Ok;
  }
  size_t remaining() const { return static_cast<size_t>(end_ - p_); }
  bool ascii() const { return format_ == PlyFormat::Ascii; }
  int line() const { return line_; }
  const std::string& bad_token() const { return bad_; }

 private:
  static double decode(PType t, const char* b) {
    auto get = [b](auto v) {
      std::memcpy(&v, b, sizeof(v));
      return static_cast<double>(v);
    };
    switch (t) {
      case PType::I8: return get(int8_t{});
      case PType::U8: return get(uint8_t{});
      case PType::I16: return get(int16_t{});
      case PType::U16: return get(uint16_t{});
      case PType::I32: return get(int32_t{});
      case PType::U32: return get(uint32_t{});
      case PType::F32: return get(float{});
      case PType::F64: return get(double{});
    }
    return 0;
  }
  Status read_ascii(double& out) {
    while (p_ < end_ && std::isspace(static_cast<unsigned char>(*p_))) {
      if (*p_ == '\n') ++line_;
      ++p_;
    }
    if (p_ == end_) return Status::End;
    const char* s = p_;
    while (p_ < end_ && !std::isspace(static_cast<unsigned char>(*p_))) ++p_;
    const char* b = (*s == '+') ? s + 1 : s;
    auto [ptr, ec] = std::from_chars(b, p_, out);
    if (ec == std::errc::result_out_of_range) {
      out = std::numeric_limits<double>::infinity();
      return Status::Ok;
    }
    if (ec != std::errc() || ptr != p_) {
      bad_.assign(s, p_);
      return Status::Bad;
    }
    return Status::Ok;
  }

  const char* p_;
  const char* end_;
  PlyFormat format_;
  int line_;
  std::string bad_;
};

struct PlyData {
  std::vector<int> vertex_slot;  // per vertex property: its column in `vertex`, or -1 when not kept
  size_t vertex_stride = 0;      // kept properties per vertex
  std::vector<double> vertex;    // the kept vertex properties, vertex_stride per vertex
  std::vector<uint32_t> triangles;
  std::vector<float> corner_uv;  // 2 per triangle corner when the faces carry `texcoord`
  bool has_faces = false;
};

class PlyReader {
 public:
  PlyReader(const std::string& path, const PlyHeader& h, const ModelLoadOptions& o, Source& src)
      : path_(path), h_(h), opt_(o), src_(src) {}

  Status read_all(PlyData& out) {
    for (const PlyElement& e : h_.elements) {
      if (Status s = check_limits(e); !s) return s;
      if (Status s = check_room(e); !s) return s;
      Status s = e.name == "vertex" ? read_vertices(e, out) : e.name == "face" ? read_faces(e, out) : skip(e);
      if (!s) return s;
    }
    return Status::Ok();
  }

 private:
  Error fail(const std::string& m) const { return Error{path_ + ": " + m}; }

  Error value_error(const PlyElement& e, uint64_t rec, Source::Status st) const {
    std::ostringstream os;
    if (st == Source::Status::End) {
      os << "file is truncated: element '" << e.name << "' ends at record " << rec << " of " << e.count;
    } else {
      os << "line " << src_.line() << ": cannot parse '" << src_.bad_token() << "' as a number (element '" << e.name
         << "', record " << rec << ")";
    }
    return fail(os.str());
  }

  Status check_limits(const PlyElement& e) const {
    if (e.name == "vertex" && e.count > opt_.max_vertices)
      return fail("declares " + std::to_string(e.count) + " vertices, more than the limit of " +
                  std::to_string(opt_.max_vertices) + " (ModelLoadOptions::max_vertices)");
    if (e.name == "face" && e.count > opt_.max_triangles)
      return fail("declares " + std::to_string(e.count) + " faces, more than the limit of " +
                  std::to_string(opt_.max_triangles) + " (ModelLoadOptions::max_triangles)");
    return Status::Ok();
  }

  /// Bounds the declared count by what the remaining bytes can hold, before anything is allocated.
  Status check_room(const PlyElement& e) const {
    uint64_t min_bytes = 0;
    for (const PlyProperty& p : e.props) min_bytes += src_.ascii() ? 2 : ptype_size(p.is_list ? p.count_type : p.type);
    if (min_bytes == 0 || e.count == 0) return Status::Ok();
    const uint64_t room = src_.remaining() + 1;
    if (e.count > room / min_bytes) {
      std::ostringstream os;
      os << "file is truncated or its header is wrong: element '" << e.name << "' declares " << e.count
         << " records of at least " << min_bytes << " bytes, but only " << src_.remaining() << " bytes remain";
      return fail(os.str());
    }
    return Status::Ok();
  }

  /// Reads a list length: an integer >= 0.
  Status read_count(const PlyElement& e, const PlyProperty& p, uint64_t rec, uint64_t& n) {
    double v = 0;
    if (auto st = src_.read(p.count_type, v); st != Source::Status::Ok) return value_error(e, rec, st);
    if (!(v >= 0) || v != std::floor(v) || v > 4294967295.0) {
      std::ostringstream os;
      os << "element '" << e.name << "' record " << rec << ": list '" << p.name << "' has an invalid length " << v;
      return fail(os.str());
    }
    n = static_cast<uint64_t>(v);
    if (!src_.ascii() && n > src_.remaining() / ptype_size(p.type))
      return fail("file is truncated: list '" + p.name + "' of element '" + e.name + "' record " + std::to_string(rec) +
                  " runs past the end of the file");
    return Status::Ok();
  }

  Status skip_values(const PlyElement& e, const PlyProperty& p, uint64_t rec, uint64_t n) {
    double v = 0;
    for (uint64_t i = 0; i < n; ++i)
      if (auto st = src_.read(p.type, v); st != Source::Status::Ok) return value_error(e, rec, st);
    return Status::Ok();
  }

  Status read_vertices(const PlyElement& e, PlyData& out) {
    out.vertex.assign(e.count * out.vertex_stride, 0.0);
    for (uint64_t r = 0; r < e.count; ++r) {
      double* row = out.vertex.data() + r * out.vertex_stride;
      for (size_t k = 0; k < e.props.size(); ++k) {
        const PlyProperty& p = e.props[k];
        double v = 0;
        if (p.is_list) {
          uint64_t n = 0;
          if (Status s = read_count(e, p, r, n); !s) return s;
          if (Status s = skip_values(e, p, r, n); !s) return s;
        } else if (auto st = src_.read(p.type, v); st != Source::Status::Ok) {
          return value_error(e, r, st);
        } else if (out.vertex_slot[k] >= 0) {
          row[out.vertex_slot[k]] = v;
        }
      }
    }
    return Status::Ok();
  }

  Status read_faces(const PlyElement& e, PlyData& out) {
    const int idx_prop = e.find({"vertex_indices", "vertex_index"});
    const int tc_prop = e.find({"texcoord"});
    if (idx_prop < 0 || !e.props[idx_prop].is_list) return skip(e);
    out.has_faces = e.count > 0;
    const uint64_t nv = vertex_count();
    out.triangles.reserve(3 * e.count);
    std::vector<double> poly, tc;
    for (uint64_t r = 0; r < e.count; ++r) {
      poly.clear();
      tc.clear();
      for (size_t k = 0; k < e.props.size(); ++k) {
        const PlyProperty& p = e.props[k];
        double v = 0;
        if (!p.is_list) {
          if (auto st = src_.read(p.type, v); st != Source::Status::Ok) return value_error(e, r, st);
          continue;
        }
        uint64_t n = 0;
        if (Status s = read_count(e, p, r, n); !s) return s;
        std::vector<double>* dst = static_cast<int>(k) == idx_prop  ? &poly
                                   : static_cast<int>(k) == tc_prop ? &tc
                                                                    : nullptr;
        for (uint64_t i = 0; i < n; ++i) {
          if (auto st = src_.read(p.type, v); st != Source::Status::Ok) return value_error(e, r, st);
          if (dst) dst->push_back(v);
        }
      }
      for (double vi : poly) {
        if (!(vi >= 0) || vi != std::floor(vi) || vi >= static_cast<double>(nv)) {
          std::ostringstream os;
          os << "face " << r << " references vertex " << vi << " but only " << nv << " vertices exist";
          return fail(os.str());
        }
      }
      if (poly.size() < 3) continue;  // degenerate polygon: nothing to draw
      const bool uv = tc_prop >= 0 && tc.size() == 2 * poly.size();
      for (size_t i = 1; i + 1 < poly.size(); ++i) {  // fan
        if (out.triangles.size() / 3 >= opt_.max_triangles)
          return fail("more than " + std::to_string(opt_.max_triangles) + " triangles after fanning polygons");
        for (size_t c : {size_t{0}, i, i + 1}) {
          out.triangles.push_back(static_cast<uint32_t>(poly[c]));
          if (uv)
            out.corner_uv.insert(out.corner_uv.end(),
                                 {static_cast<float>(tc[2 * c]), static_cast<float>(tc[2 * c + 1])});
        }
      }
    }
    if (!out.corner_uv.empty() && out.corner_uv.size() != 2 * out.triangles.size()) out.corner_uv.clear();
    return Status::Ok();
  }

  Status skip(const PlyElement& e) {
    // Records without properties take no bytes: nothing to skip, however many the header declares (a fuzz
    // finding: 22 billion of them kept this loop busy for minutes).
    if (e.props.empty()) return Status::Ok();
    for (uint64_t r = 0; r < e.count; ++r) {
      for (const PlyProperty& p : e.props) {
        uint64_t n = 1;
        if (p.is_list)
          if (Status s = read_count(e, p, r, n); !s) return s;
        if (Status s = skip_values(e, p, r, n); !s) return s;
      }
    }
    return Status::Ok();
  }

  uint64_t vertex_count() const {
    for (const PlyElement& e : h_.elements)
      if (e.name == "vertex") return e.count;
    return 0;
  }

  const std::string& path_;
  const PlyHeader& h_;
  const ModelLoadOptions& opt_;
  Source& src_;
};

/// `path` names the file in errors; `dir` is its folder, "" for bytes from the network (no texture file, no
/// sites sidecar).
Result<Model> load_ply_impl(const std::string* bytes, const std::string& path, const std::string& dir,
                            const ModelLoadOptions& options) {
  Result<PlyHeader> header = parse_header(*bytes, path);
  if (!header) return header.error();
  const PlyHeader& h = *header;
  const PlyElement* ve = nullptr;
  for (const PlyElement& e : h.elements)
    if (e.name == "vertex") ve = &e;
  if (!ve) return Error{path + ": the header declares no 'vertex' element"};
  const int ix = ve->find({"x"}), iy = ve->find({"y"}), iz = ve->find({"z"});
  if (ix < 0 || iy < 0 || iz < 0 || ve->props[ix].is_list || ve->props[iy].is_list || ve->props[iz].is_list)
    return Error{path + ": the vertex element needs scalar x, y and z properties"};

  // Vertex properties we use; only these are kept while reading.
  auto role = [&](std::initializer_list<std::string_view> names) {
    const int k = ve->find(names);
    return (k >= 0 && !ve->props[k].is_list) ? k : -1;
  };
  const int inx = role({"nx", "normal_x"}), iny = role({"ny", "normal_y"}), inz = role({"nz", "normal_z"});
  const int ir = role({"red", "r", "diffuse_red"}), ig = role({"green", "g", "diffuse_green"}),
            ib = role({"blue", "b", "diffuse_blue"}), ia = role({"alpha", "a", "diffuse_alpha"});
  const int iu = role({"texture_u", "s", "u", "texcoord_u"}), iv = role({"texture_v", "t", "v", "texcoord_v"});
  const bool normals = inx >= 0 && iny >= 0 && inz >= 0, colors = ir >= 0 && ig >= 0 && ib >= 0;
  const bool vertex_uv = iu >= 0 && iv >= 0;
  PlyData data;
  data.vertex_slot.assign(ve->props.size(), -1);
  for (int k : {ix, iy, iz, inx, iny, inz, ir, ig, ib, ia, iu, iv})
    if (k >= 0 && data.vertex_slot[k] < 0) data.vertex_slot[k] = static_cast<int>(data.vertex_stride++);

  Source src(std::string_view(*bytes).substr(h.data_offset), h.format, h.header_lines + 1);
  if (Status s = PlyReader(path, h, options, src).read_all(data); !s) return s.error();

  Model m;
  detail::set_identity(m, path, options);
  const double scale = detail::unit_scale(options.units);
  const size_t nv = ve->count, stride = data.vertex_stride;
  auto color8 = [&](int k, double v) -> uint8_t {
    const PType t = ve->props[k].type;
    if (is_float(t)) return detail::unorm_to_u8(v);
    if (t == PType::U16 || t == PType::I16) v /= 257.0;
    return static_cast<uint8_t>(std::lround(std::clamp(v, 0.0, 255.0)));
  };
  m.positions.resize(nv);
  if (normals) m.normals.resize(nv);
  if (colors) m.colors.resize(nv);
  if (vertex_uv) m.uvs.resize(nv);
  for (size_t i = 0; i < nv; ++i) {
    const double* cols = data.vertex.data() + i * stride;
    auto row = [&](int k) { return cols[data.vertex_slot[k]]; };
    m.positions[i] = (Eigen::Vector3d(row(ix), row(iy), row(iz)) * scale).cast<float>();
    if (!m.positions[i].allFinite()) {
      std::ostringstream os;
      os << path << ": vertex " << i << " has a non-finite coordinate (" << row(ix) << " " << row(iy) << " " << row(iz)
         << ")";
      return Error{os.str()};
    }
    if (normals) {
      m.normals[i] = Eigen::Vector3d(row(inx), row(iny), row(inz)).cast<float>();
      if (!m.normals[i].allFinite()) return Error{path + ": vertex " + std::to_string(i) + " has a non-finite normal"};
    }
    if (colors) {
      const double c[4] = {row(ir), row(ig), row(ib), ia >= 0 ? row(ia) : 255.0};
      if (!std::isfinite(c[0]) || !std::isfinite(c[1]) || !std::isfinite(c[2]) || !std::isfinite(c[3]))
        return Error{path + ": vertex " + std::to_string(i) + " has a non-finite colour"};
      m.colors[i] =
          Rgba8{color8(ir, c[0]), color8(ig, c[1]), color8(ib, c[2]), ia >= 0 ? color8(ia, c[3]) : uint8_t{255}};
    }
    if (vertex_uv) {
      // PLY/OBJ texture coordinates have v up (v = 0 is the bottom row); Model::uvs has v down.
      m.uvs[i] = Eigen::Vector2f(static_cast<float>(row(iu)), 1.0f - static_cast<float>(row(iv)));
      if (!m.uvs[i].allFinite())
        return Error{path + ": vertex " + std::to_string(i) + " has a non-finite texture coordinate"};
    }
  }
  data.vertex = {};
  m.kind = data.has_faces ? ModelKind::Mesh : ModelKind::PointSet;
  m.indices = std::move(data.triangles);
  for (float f : data.corner_uv)
    if (!std::isfinite(f)) return Error{path + ": a face has a non-finite texture coordinate"};

  // Texture named in the header (`comment TextureFile x.png`); used only when something maps it.
  const bool has_uv = vertex_uv || !data.corner_uv.empty();
  if (!h.texture_file.empty() && has_uv && m.kind == ModelKind::Mesh) {
    if (dir.empty() || options.external_files == ExternalFiles::None)
      return Error{path + ": comment TextureFile: names an external file; a model sent to the server must be "
                          "self-contained (send a .glb with the texture in its binary chunk)"};
    // Confined to the model's folder (core/file_access.hpp) and bounded like the model itself.
    Result<std::string> tex_bytes = read_confined_file(dir, h.texture_file, options.max_file_bytes);
    if (!tex_bytes) return Error{path + ": comment TextureFile: " + tex_bytes.message()};
    Result<Image<Rgba8>> tex = detail::decode_rgba_image(*tex_bytes, "'" + h.texture_file + "'");
    if (!tex) return Error{path + ": comment TextureFile: " + tex.message()};
    m.texture = std::move(*tex);
    if (!vertex_uv) detail::split_corner_uvs(m, data.corner_uv);
  } else {
    m.uvs.clear();
  }
  if (m.kind == ModelKind::PointSet && options.point_radius > 0)
    m.radii.assign(m.positions.size(), options.point_radius);

  if (!dir.empty()) {
    Result<std::vector<CorrelationSite>> sites = detail::read_sites_sidecar(path, scale);
    if (!sites) return sites.error();
    m.sites = std::move(*sites);
  }
  if (Status s = finalize_model(m, path); !s) return s.error();
  return m;
}

}  // namespace

Result<Model> load_ply(const std::string& path, const ModelLoadOptions& options) {
  return detail::guarded(path, [&]() -> Result<Model> {
    Result<std::string> bytes = detail::read_file_bytes(path, options.max_file_bytes);
    if (!bytes) return bytes.error();
    return load_ply_impl(&*bytes, path, detail::directory_of(path), options);
  });
}

namespace detail {
Result<Model> load_ply_bytes(const std::string& bytes, const std::string& name, const ModelLoadOptions& options) {
  return guarded(name, [&]() -> Result<Model> {
    if (bytes.size() > options.max_file_bytes)
      return Error{name + ": file is " + std::to_string(bytes.size()) + " bytes, more than the limit of " +
                   std::to_string(options.max_file_bytes)};
    return load_ply_impl(&bytes, name, "", options);
  });
}
}  // namespace detail

}  // namespace hvs
