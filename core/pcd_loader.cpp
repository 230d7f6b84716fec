// PCD reader (PCL point cloud format v0.5-0.7): ascii, binary and binary_compressed (LZF, written here).
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <string_view>

#include "core/loader_util.hpp"
#include "core/model_io.hpp"

namespace hvs {
namespace {

struct PcdField {
  std::string name;
  int size = 4;
  char type = 'F';  // F, I or U
  int count = 1;
  size_t offset = 0;  // byte offset in a binary point record
};

enum class PcdData { Ascii, Binary, BinaryCompressed };

struct PcdHeader {
  std::vector<PcdField> fields;
  uint64_t width = 0, height = 1, points = 0;
  bool have_points = false;
  PcdData data = PcdData::Ascii;
  size_t data_offset = 0;
  size_t record_size = 0;
  int header_lines = 0;
  int find(std::string_view n) const {
    for (size_t i = 0; i < fields.size(); ++i)
      if (fields[i].name == n) return static_cast<int>(i);
    return -1;
  }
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

template <typename T>
bool parse_num(std::string_view s, T& v) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size();
}

Result<PcdHeader> parse_header(std::string_view bytes, const std::string& path) {
  auto fail = [&](const std::string& m) { return Error{path + ": " + m}; };
  PcdHeader h;
  std::vector<int> sizes, counts;
  std::vector<char> types;
  size_t pos = 0;
  bool done = false;
  while (!done) {
    const size_t nl = bytes.find('\n', pos);
    if (nl == std::string_view::npos)
      return fail(h.header_lines == 0 ? "empty file" : "file is truncated: the header has no DATA line");
    const std::string_view line = bytes.substr(pos, nl - pos);
    pos = nl + 1;
    ++h.header_lines;
    const auto tok = split_ws(line);
    if (tok.empty() || tok[0][0] == '#') continue;
    const std::string where = "header line " + std::to_string(h.header_lines) + ": ";
    const std::string_view key = tok[0];
    auto ints = [&](std::vector<int>& out) -> Status {
      for (size_t i = 1; i < tok.size(); ++i) {
        int v = 0;
        if (!parse_num(tok[i], v) || v <= 0)
          return fail(where + "bad " + std::string(key) + " value '" + std::string(tok[i]) + "'");
        out.push_back(v);
      }
      return Status::Ok();
    };
    if (key == "VERSION" || key == "VIEWPOINT") {
      continue;
    } else if (key == "FIELDS" || key == "COLUMNS") {
      for (size_t i = 1; i < tok.size(); ++i) h.fields.push_back({std::string(tok[i])});
    } else if (key == "SIZE") {
      if (Status s = ints(sizes); !s) return s.error();
    } else if (key == "COUNT") {
      if (Status s = ints(counts); !s) return s.error();
    } else if (key == "TYPE") {
      for (size_t i = 1; i < tok.size(); ++i) {
        if (tok[i].size() != 1 || std::string_view("FIU").find(tok[i][0]) == std::string_view::npos)
          return fail(where + "bad TYPE '" + std::string(tok[i]) + "' (expected F, I or U)");
        types.push_back(tok[i][0]);
      }
    } else if (key == "WIDTH" || key == "HEIGHT" || key == "POINTS") {
      uint64_t v = 0;
      if (tok.size() != 2 || !parse_num(tok[1], v)) return fail(where + "bad " + std::string(key) + " line");
      (key == "WIDTH" ? h.width : key == "HEIGHT" ? h.height : h.points) = v;
      if (key == "POINTS") h.have_points = true;
    } else if (key == "DATA") {
      if (tok.size() != 2) return fail(where + "bad DATA line");
      if (tok[1] == "ascii")
        h.data = PcdData::Ascii;
      else if (tok[1] == "binary")
        h.data = PcdData::Binary;
      else if (tok[1] == "binary_compressed")
        h.data = PcdData::BinaryCompressed;
      else
        return fail(where + "unsupported DATA '" + std::string(tok[1]) + "'");
      done = true;
    } else {
      return fail(where + "unknown header keyword '" + std::string(key) + "' (not a PCD file?)");
    }
  }
  const size_t nf = h.fields.size();
  if (nf == 0) return fail("the header has no FIELDS line");
  if (counts.empty()) counts.assign(nf, 1);
  if (sizes.size() != nf || types.size() != nf || counts.size() != nf)
    return fail("FIELDS, SIZE, TYPE and COUNT have different lengths (" + std::to_string(nf) + ", " +
                std::to_string(sizes.size()) + ", " + std::to_string(types.size()) + ", " +
                std::to_string(counts.size()) + ")");
  for (size_t i = 0; i < nf; ++i) {
    PcdField& f = h.fields[i];
    f.size = sizes[i];
    f.type = types[i];
    f.count = counts[i];
    const bool ok =
        f.type == 'F' ? (f.size == 4 || f.size == 8) : (f.size == 1 || f.size == 2 || f.size == 4 || f.size == 8);
    if (!ok)
      return fail("field '" + f.name + "' has an unsupported SIZE " + std::to_string(f.size) + " for TYPE " + f.type);
    if (f.count > 1 << 20) return fail("field '" + f.name + "' has an absurd COUNT " + std::to_string(f.count));
    f.offset = h.record_size;
    h.record_size += static_cast<size_t>(f.size) * f.count;
  }
  if (!h.have_points) h.points = h.width * h.height;
  h.data_offset = pos;
  return h;
}

/// LZF decompression (liblzf format, as PCL writes it). Fails instead of reading or writing out of bounds.
bool lzf_decompress(const uint8_t* in, size_t in_len, uint8_t* out, size_t out_len) {
  const uint8_t* ip = in;
  const uint8_t* const in_end = in + in_len;
  uint8_t* op = out;
  uint8_t* const out_end = out + out_len;
  while (ip < in_end) {
    const unsigned ctrl = *ip++;
    if (ctrl < 32) {  // literal run of ctrl + 1 bytes
      const size_t len = ctrl + 1;
      if (static_cast<size_t>(in_end - ip) < len || static_cast<size_t>(out_end - op) < len) return false;
      std::memcpy(op, ip, len);
      op += len;
      ip += len;
    } else {  // back reference
      size_t len = ctrl >> 5;
      if (ip >= in_end) return false;
      if (len == 7) {
        len += *ip++;
        if (ip >= in_end) return false;
      }
      const size_t back = ((ctrl & 0x1f) << 8) + *ip++ + 1;
      len += 2;
      if (back > static_cast<size_t>(op - out) || static_cast<size_t>(out_end - op) < len) return false;
      const uint8_t* ref = op - back;
      for (size_t i = 0; i < len; ++i) *op++ = *ref++;  // may overlap: byte by byte
    }
  }
  return op == out_end;
}

/// A field value: as a number, and as raw 32 bits (for packed rgb / rgba).
struct Value {
  double number = 0;
  uint32_t bits = 0;
};

Value decode_binary(const PcdField& f, const uint8_t* p) {
  Value v;
  auto get = [&](auto x) {
    std::memcpy(&x, p, sizeof(x));
    v.number = static_cast<double>(x);
  };
  if (f.type == 'F')
    f.size == 4 ? get(float{}) : get(double{});
  else if (f.type == 'I')
    f.size == 1 ? get(int8_t{}) : f.size == 2 ? get(int16_t{}) : f.size == 4 ? get(int32_t{}) : get(int64_t{});
  else
    f.size == 1 ? get(uint8_t{}) : f.size == 2 ? get(uint16_t{}) : f.size == 4 ? get(uint32_t{}) : get(uint64_t{});
  if (f.size == 4) std::memcpy(&v.bits, p, 4);
  return v;
}

bool decode_ascii(const PcdField& f, std::string_view tok, Value& v) {
  if (!tok.empty() && tok[0] == '+') tok.remove_prefix(1);
  double d = 0;
  auto [ptr, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), d);
  if (ec == std::errc::result_out_of_range)
    d = std::numeric_limits<double>::infinity();
  else if (ec != std::errc() || ptr != tok.data() + tok.size())
    return false;
  v.number = d;
  if (f.type == 'F') {
    const float fl = static_cast<float>(d);
    std::memcpy(&v.bits, &fl, 4);  // PCL writes packed rgb as the float with those bits
  } else {
    v.bits = (d >= 0 && d <= 4294967295.0) ? static_cast<uint32_t>(d) : 0u;
  }
  return true;
}

Result<Model> load_pcd_impl(const std::string& path, const ModelLoadOptions& options) {
  Result<std::string> bytes = detail::read_file_bytes(path, options.max_file_bytes);
  if (!bytes) return bytes.error();
  Result<PcdHeader> hr = parse_header(*bytes, path);
  if (!hr) return hr.error();
  const PcdHeader& h = *hr;
  auto fail = [&](const std::string& m) { return Error{path + ": " + m}; };
  const int fx = h.find("x"), fy = h.find("y"), fz = h.find("z");
  if (fx < 0 || fy < 0 || fz < 0) return fail("the cloud has no x, y and z fields");
  const int fnx = h.find("normal_x"), fny = h.find("normal_y"), fnz = h.find("normal_z");
  const bool has_normals = fnx >= 0 && fny >= 0 && fnz >= 0;
  int fc = h.find("rgb");
  if (fc < 0) fc = h.find("rgba");
  if (fc >= 0 && h.fields[fc].size != 4) return fail("field '" + h.fields[fc].name + "' must have SIZE 4");
  if (h.points > options.max_vertices)
    return fail("declares " + std::to_string(h.points) + " points, more than the limit of " +
                std::to_string(options.max_vertices) + " (ModelLoadOptions::max_vertices)");
  if (h.points == 0) return fail("the cloud has no points");

  const std::string_view body = std::string_view(*bytes).substr(h.data_offset);
  const size_t n = h.points, rec = h.record_size;
  // Binary data in structure-of-arrays order (binary_compressed) or array-of-structures (binary).
  std::vector<uint8_t> soa;
  if (h.data == PcdData::Binary) {
    if (body.size() / rec < n)
      return fail("file is truncated: " + std::to_string(n) + " points of " + std::to_string(rec) + " bytes need " +
                  std::to_string(n * rec) + " bytes of data, but only " + std::to_string(body.size()) + " remain");
  } else if (h.data == PcdData::BinaryCompressed) {
    if (body.size() < 8) return fail("file is truncated: binary_compressed data has no size words");
    uint32_t csize = 0, usize = 0;
    std::memcpy(&csize, body.data(), 4);
    std::memcpy(&usize, body.data() + 4, 4);
    // LZF turns 3 input bytes into at most 264 (a back reference of 7 + 255 + 2): a larger size is a lie, and
    // would otherwise be allocated before decompression finds out.
    if (usize > uint64_t{88} * csize)
      return fail("binary_compressed data says " + std::to_string(usize) + " uncompressed bytes, more than " +
                  std::to_string(csize) + " compressed LZF bytes can hold");
    if (rec != 0 && n > std::numeric_limits<uint64_t>::max() / rec) return fail("the point records are too large");
    if (usize != static_cast<uint64_t>(n) * rec)
      return fail("binary_compressed data says " + std::to_string(usize) + " uncompressed bytes, but " +
                  std::to_string(n) + " points need " + std::to_string(n * rec));
    if (csize > body.size() - 8)
      return fail("file is truncated: compressed data of " + std::to_string(csize) + " bytes, only " +
                  std::to_string(body.size() - 8) + " remain");
    soa.resize(usize);
    if (!lzf_decompress(reinterpret_cast<const uint8_t*>(body.data()) + 8, csize, soa.data(), usize))
      return fail("corrupt binary_compressed data (LZF decompression failed)");
  } else if (body.size() / (2 * h.fields.size()) + 1 < n) {
    return fail("file is truncated: " + std::to_string(n) + " ascii points cannot fit in " +
                std::to_string(body.size()) + " bytes");
  }

  Model m;
  detail::set_identity(m, path, options);
  m.kind = ModelKind::PointSet;
  const double scale = detail::unit_scale(options.units);
  m.positions.reserve(n);
  if (has_normals) m.normals.reserve(n);
  if (fc >= 0) m.colors.reserve(n);

  std::vector<Value> vals(h.fields.size());  // first element of each field for the current point
  size_t apos = 0;
  int aline = h.header_lines + 1;
  auto next_token = [&](std::string_view& tok) {
    while (apos < body.size() && std::isspace(static_cast<unsigned char>(body[apos]))) {
      if (body[apos] == '\n') ++aline;
      ++apos;
    }
    const size_t s = apos;
    while (apos < body.size() && !std::isspace(static_cast<unsigned char>(body[apos]))) ++apos;
    tok = body.substr(s, apos - s);
    return !tok.empty();
  };
  for (size_t i = 0; i < n; ++i) {
    for (size_t k = 0; k < h.fields.size(); ++k) {
      const PcdField& f = h.fields[k];
      if (h.data == PcdData::Ascii) {
        for (int c = 0; c < f.count; ++c) {
          std::string_view tok;
          if (!next_token(tok))
            return fail("file is truncated: ascii data ends at point " + std::to_string(i) + " of " +
                        std::to_string(n));
          Value v;
          if (!decode_ascii(f, tok, v))
            return fail("line " + std::to_string(aline) + ": cannot parse '" + std::string(tok) + "' (field '" +
                        f.name + "', point " + std::to_string(i) + ")");
          if (c == 0) vals[k] = v;
        }
      } else if (h.data == PcdData::Binary) {
        vals[k] = decode_binary(f, reinterpret_cast<const uint8_t*>(body.data()) + i * rec + f.offset);
      } else {
        const size_t elem = static_cast<size_t>(f.size) * f.count;
        vals[k] = decode_binary(f, soa.data() + f.offset * n + i * elem);
      }
    }
    const Eigen::Vector3d p(vals[fx].number, vals[fy].number, vals[fz].number);
    if (std::isnan(p.x()) || std::isnan(p.y()) || std::isnan(p.z())) continue;  // invalid point (PCL convention)
    const Eigen::Vector3f pf = (p * scale).cast<float>();
    if (!pf.allFinite()) {
      std::ostringstream os;
      os << "point " << i << " has an infinite coordinate (" << p.transpose() << ")";
      return fail(os.str());
    }
    m.positions.push_back(pf);
    if (has_normals) {
      const Eigen::Vector3f nrm = Eigen::Vector3d(vals[fnx].number, vals[fny].number, vals[fnz].number).cast<float>();
      m.normals.push_back(nrm.allFinite() ? nrm : Eigen::Vector3f::Zero());  // recomputed in finalize_model
    }
    if (fc >= 0) {
      const uint32_t c = vals[fc].bits;
      m.colors.push_back(Rgba8{static_cast<uint8_t>((c >> 16) & 255), static_cast<uint8_t>((c >> 8) & 255),
                               static_cast<uint8_t>(c & 255), 255});
    }
  }
  if (m.positions.empty()) return fail("the cloud has no finite points (all " + std::to_string(n) + " are NaN)");
  if (options.point_radius > 0) m.radii.assign(m.positions.size(), options.point_radius);
  Result<std::vector<CorrelationSite>> sites = detail::read_sites_sidecar(path, scale);
  if (!sites) return sites.error();
  m.sites = std::move(*sites);
  if (Status s = finalize_model(m, path); !s) return s.error();
  return m;
}

}  // namespace

Result<Model> load_pcd(const std::string& path, const ModelLoadOptions& options) {
  return detail::guarded(path, [&] { return load_pcd_impl(path, options); });
}

}  // namespace hvs
