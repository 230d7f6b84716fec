// BOP19 results CSV: scene_id,im_id,obj_id,score,R,t,time (R row-major, t in mm).
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string_view>

#include "core/bop.hpp"
#include "core/loader_util.hpp"

namespace hvs {
namespace {

constexpr std::string_view kHeader = "scene_id,im_id,obj_id,score,R,t,time";

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

bool parse_double(std::string_view s, double& v) {
  s = trim(s);
  if (!s.empty() && s[0] == '+') s.remove_prefix(1);
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size() && !s.empty();
}

/// Whitespace-separated numbers; exactly n of them.
bool parse_numbers(std::string_view s, size_t n, double* out, std::string& problem) {
  size_t k = 0, i = 0;
  while (i < s.size()) {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    size_t j = i;
    while (j < s.size() && !std::isspace(static_cast<unsigned char>(s[j]))) ++j;
    if (j == i) break;
    const std::string_view tok = s.substr(i, j - i);
    if (k == n) {
      problem = "has more than " + std::to_string(n) + " numbers";
      return false;
    }
    if (!parse_double(tok, out[k])) {
      problem = "'" + std::string(tok) + "' is not a number";
      return false;
    }
    ++k;
    i = j;
  }
  if (k != n) {
    problem = "has " + std::to_string(k) + " numbers, expected " + std::to_string(n);
    return false;
  }
  return true;
}

/// Parses one data row; returns an empty string on success, else the problem.
std::string parse_row(std::string_view line, BopResultRow& row) {
  std::vector<std::string_view> f;
  size_t start = 0;
  while (true) {
    const size_t comma = line.find(',', start);
    f.push_back(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (f.size() != 7) return "expected 7 comma-separated fields, got " + std::to_string(f.size());
  const char* id_names[3] = {"scene_id", "im_id", "obj_id"};
  int ids[3];
  for (int k = 0; k < 3; ++k) {
    const std::string_view s = trim(f[k]);
    auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), ids[k]);
    if (s.empty() || ec != std::errc() || p != s.data() + s.size())
      return std::string(id_names[k]) + " '" + std::string(s) + "' is not an integer";
    if (ids[k] < 0) return std::string(id_names[k]) + " " + std::to_string(ids[k]) + " is negative";
  }
  double score = 0, time = 0, R[9], t[3];
  if (!parse_double(f[3], score)) return "score '" + std::string(trim(f[3])) + "' is not a number";
  if (!std::isfinite(score)) return "score is not finite";
  std::string problem;
  if (!parse_numbers(f[4], 9, R, problem)) return "R " + problem;
  if (!parse_numbers(f[5], 3, t, problem)) return "t " + problem;
  if (!parse_double(f[6], time)) return "time '" + std::string(trim(f[6])) + "' is not a number";
  if (!std::isfinite(time)) return "time is not finite";
  for (double v : R)
    if (!std::isfinite(v)) return "R contains a non-finite number";
  for (double& v : t) {
    if (!std::isfinite(v)) return "t contains a non-finite number";
    v *= 1e-3;  // mm -> m
  }
  row.scene_id = ids[0];
  row.im_id = ids[1];
  row.hypothesis.model_id = ids[2];
  row.hypothesis.prior_score = score;
  const Pose pose = Pose::from_row_major(R, t);
  if (Status s = pose.validate(kBopRotationTolerance); !s) return "R: " + s.message();
  row.hypothesis.T_cam_model = pose.orthonormalized();
  row.time = time;
  return {};
}

Result<BopResults> read_results(const std::string& path, size_t max_rows) {
  Result<std::string> bytes = detail::read_file_bytes(path);
  if (!bytes) return bytes.error();
  std::string_view text(*bytes);
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 BOM
  BopResults out;
  size_t pos = 0;
  int line_no = 0;
  bool header = false;
  while (pos < text.size()) {
    size_t nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    const std::string_view line = trim(text.substr(pos, nl - pos));
    pos = nl + 1;
    ++line_no;
    if (line.empty()) continue;
    if (!header) {
      if (line != kHeader)
        return Error{path + ":" + std::to_string(line_no) + ": expected the header '" + std::string(kHeader) +
                     "', got '" + std::string(line.substr(0, 80)) + "'"};
      header = true;
      continue;
    }
    if (out.rows.size() >= max_rows) {
      out.errors.push_back({line_no, path + ":" + std::to_string(line_no) + ": more than " + std::to_string(max_rows) +
                                         " rows; this and the following lines were not read"});
      break;
    }
    BopResultRow row;
    row.line = line_no;
    const std::string problem = parse_row(line, row);
    if (problem.empty())
      out.rows.push_back(row);
    else
      out.errors.push_back({line_no, path + ":" + std::to_string(line_no) + ": " + problem});
  }
  if (!header) return Error{path + ": empty file (no header '" + std::string(kHeader) + "')"};
  return out;
}

}  // namespace

Result<BopResults> read_bop_results(const std::string& path, size_t max_rows) {
  return detail::guarded(path, [&] { return read_results(path, max_rows); });
}

Status write_bop_results(const std::string& path, const std::vector<BopResultRow>& rows) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return Error{path + ": cannot open the file for writing"};
  out << kHeader << "\n";
  char buf[96];
  for (size_t i = 0; i < rows.size(); ++i) {
    const BopResultRow& r = rows[i];
    const Pose& T = r.hypothesis.T_cam_model;
    if (r.scene_id < 0 || r.im_id < 0 || r.hypothesis.model_id < 0)
      return Error{path + ": row " + std::to_string(i) + " has a negative id"};
    if (!std::isfinite(r.hypothesis.prior_score) || !std::isfinite(r.time) || !T.R.allFinite() || !T.t.allFinite())
      return Error{path + ": row " + std::to_string(i) + " has a non-finite value"};
    out << r.scene_id << ',' << r.im_id << ',' << r.hypothesis.model_id << ',';
    std::snprintf(buf, sizeof(buf), "%.9g", r.hypothesis.prior_score);
    out << buf << ',';
    for (int k = 0; k < 9; ++k) {
      std::snprintf(buf, sizeof(buf), "%.9g", T.R(k / 3, k % 3));
      out << (k ? " " : "") << buf;
    }
    out << ',';
    for (int k = 0; k < 3; ++k) {
      std::snprintf(buf, sizeof(buf), "%.10g", T.t[k] * 1e3);  // m -> mm; 0.1 um resolution up to 1 km
      out << (k ? " " : "") << buf;
    }
    std::snprintf(buf, sizeof(buf), "%.6g", r.time);
    out << ',' << buf << '\n';
  }
  out.flush();
  if (!out) return Error{path + ": write error"};
  return Status::Ok();
}

}  // namespace hvs
