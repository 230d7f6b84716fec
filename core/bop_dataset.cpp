// BOP dataset reader (scenewise layout): models_info.json, scene_camera.json, scene_gt.json, frames, models.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/bop.hpp"
#include "core/loader_util.hpp"
#include "core/model_files.hpp"

namespace hvs {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

std::string id6(int id) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d", id);
  return buf;
}

Result<json> read_json(const std::string& path) {
  Result<std::string> bytes = detail::read_file_bytes(path, uint64_t{1} << 31);
  if (!bytes) return bytes.error();
  try {
    return json::parse(*bytes);
  } catch (const std::exception& e) {
    return Error{path + ": invalid JSON (" + e.what() + ")"};
  }
}

/// Image/object ids are JSON object keys ("3", not "000003").
Result<int> parse_id(const std::string& key, const std::string& what) {
  size_t used = 0;
  long v = -1;
  try {
    v = std::stol(key, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != key.size() || v < 0 || v > 999999999)
    return Error{what + ": key '" + key + "' is not a non-negative integer id"};
  return static_cast<int>(v);
}

/// Exactly n finite numbers from json array `j`.
Status numbers(const json& j, size_t n, double* out, const std::string& what) {
  if (!j.is_array() || j.size() != n) return Error{what + " must be an array of " + std::to_string(n) + " numbers"};
  for (size_t i = 0; i < n; ++i) {
    if (!j[i].is_number()) return Error{what + " must be an array of " + std::to_string(n) + " numbers"};
    out[i] = j[i].get<double>();
    if (!std::isfinite(out[i])) return Error{what + " contains a non-finite number"};
  }
  return Status::Ok();
}

Result<double> number(const json& obj, const char* key, const std::string& what) {
  if (!obj.contains(key) || !obj.at(key).is_number())
    return Error{what + ": \"" + key + "\" is missing or not a number"};
  const double v = obj.at(key).get<double>();
  if (!std::isfinite(v)) return Error{what + ": \"" + key + "\" is not finite"};
  return v;
}

/// R (9, row-major) and t (3, mm) -> validated pose in metres.
Result<Pose> pose_from(const json& obj, const char* rkey, const char* tkey, const std::string& what) {
  double R[9], t[3];
  if (!obj.contains(rkey) || !obj.contains(tkey)) return Error{what + ": needs \"" + rkey + "\" and \"" + tkey + "\""};
  if (Status s = numbers(obj.at(rkey), 9, R, what + ": \"" + rkey + "\""); !s) return s.error();
  if (Status s = numbers(obj.at(tkey), 3, t, what + ": \"" + tkey + "\""); !s) return s.error();
  for (double& v : t) v *= 1e-3;
  const Pose p = Pose::from_row_major(R, t);
  if (Status s = p.validate(kBopRotationTolerance); !s) return Error{what + ": " + s.message()};
  return p.orthonormalized();
}

}  // namespace

std::string BopDataset::scene_dir(int scene_id) const { return split_dir() + "/" + id6(scene_id); }
std::string BopDataset::model_path(int obj_id) const {
  return root + "/models/" + model_file_name(obj_id, ModelFormat::Ply);
}

std::vector<int> BopDataset::scene_ids() const {
  std::vector<int> ids;
  std::error_code ec;
  for (fs::directory_iterator it(split_dir(), ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (!it->is_directory(ec) || name.empty() ||
        !std::all_of(name.begin(), name.end(), [](unsigned char c) { return std::isdigit(c) != 0; }))
      continue;
    if (name.size() <= 9) ids.push_back(std::stoi(name));
  }
  std::sort(ids.begin(), ids.end());
  return ids;
}

Result<BopDataset> open_bop_dataset(const std::string& root, const std::string& split) {
  std::error_code ec;
  if (!fs::is_directory(root, ec)) return Error{root + ": BOP dataset folder does not exist"};
  BopDataset ds;
  ds.root = root;
  ds.split = split;
  if (!fs::is_directory(ds.split_dir(), ec))
    return Error{ds.split_dir() + ": split folder '" + split + "' does not exist"};
  const std::string info = root + "/models/models_info.json";
  if (detail::file_exists(info)) {
    Result<std::map<int, BopModelInfo>> mi = read_models_info(info);
    if (!mi) return mi.error();
    ds.models_info = std::move(*mi);
  }
  return ds;
}

Result<std::map<int, BopCameraEntry>> read_scene_camera(const std::string& path) {
  Result<json> doc = read_json(path);
  if (!doc) return doc.error();
  if (!doc->is_object()) return Error{path + ": expected an object keyed by image id"};
  std::map<int, BopCameraEntry> out;
  try {
    for (const auto& [key, e] : doc->items()) {
      const std::string what = path + ": image " + key;
      Result<int> id = parse_id(key, path);
      if (!id) return id.error();
      if (!e.is_object()) return Error{what + ": entry must be an object"};
      if (!e.contains("cam_K")) {
        if (e.contains("cam_model"))
          return Error{what + ": \"cam_model\" (BOP24 fisheye) is not supported; need \"cam_K\""};
        return Error{what + ": \"cam_K\" is missing"};
      }
      double K[9];
      if (Status s = numbers(e.at("cam_K"), 9, K, what + ": \"cam_K\""); !s) return s.error();
      if (std::abs(K[1]) > 1e-9 || K[3] != 0 || K[6] != 0 || K[7] != 0 || std::abs(K[8] - 1) > 1e-12)
        return Error{what + ": \"cam_K\" must be [fx 0 cx; 0 fy cy; 0 0 1] (skew is not supported)"};
      BopCameraEntry c;
      c.camera = Camera{K[0], K[4], K[2], K[5], 0, 0};
      if (!(K[0] > 0) || !(K[4] > 0)) return Error{what + ": \"cam_K\" focal lengths must be > 0"};
      if (e.contains("depth_scale")) {
        Result<double> ds = number(e, "depth_scale", what);
        if (!ds) return ds.error();
        if (!(*ds > 0)) return Error{what + ": \"depth_scale\" must be > 0"};
        c.depth_scale = *ds;
      }
      if (e.contains("cam_R_w2c") || e.contains("cam_t_w2c")) {
        Result<Pose> p = pose_from(e, "cam_R_w2c", "cam_t_w2c", what);
        if (!p) return p.error();
        c.T_cam_world = *p;
      }
      if (e.contains("width") && e.contains("height") && e["width"].is_number_integer() &&
          e["height"].is_number_integer()) {
        // As 64-bit first: get<int>() would wrap 4294967936 to 640.
        const int64_t w = e["width"].get<int64_t>(), h = e["height"].get<int64_t>();
        if (w <= 0 || h <= 0 || w > Camera::kMaxSide || h > Camera::kMaxSide)
          return Error{what + ": \"width\" and \"height\" must be in 1.." + std::to_string(Camera::kMaxSide) +
                       " (Camera::kMaxSide), got " + std::to_string(w) + "x" + std::to_string(h)};
        c.camera.width = static_cast<int>(w);
        c.camera.height = static_cast<int>(h);
      }
      out[*id] = c;
    }
  } catch (const std::exception& ex) {
    return Error{path + ": " + ex.what()};
  }
  return out;
}

Result<std::map<int, std::vector<BopGtEntry>>> read_scene_gt(const std::string& path) {
  Result<json> doc = read_json(path);
  if (!doc) return doc.error();
  if (!doc->is_object()) return Error{path + ": expected an object keyed by image id"};
  std::map<int, std::vector<BopGtEntry>> out;
  try {
    for (const auto& [key, list] : doc->items()) {
      Result<int> id = parse_id(key, path);
      if (!id) return id.error();
      if (!list.is_array()) return Error{path + ": image " + key + ": expected a list of instances"};
      std::vector<BopGtEntry>& v = out[*id];
      for (size_t i = 0; i < list.size(); ++i) {
        const std::string what = path + ": image " + key + " instance " + std::to_string(i);
        const json& e = list[i];
        // As 64-bit first: get<int>() would wrap 4294967301 to 5.
        if (!e.is_object() || !e.contains("obj_id") || !e.at("obj_id").is_number_integer() ||
            e.at("obj_id").get<int64_t>() < 0 || e.at("obj_id").get<int64_t>() > 999999999)
          return Error{what + ": \"obj_id\" is missing or not an integer in 0..999999999"};
        Result<Pose> p = pose_from(e, "cam_R_m2c", "cam_t_m2c", what);
        if (!p) return p.error();
        v.push_back({static_cast<int>(e.at("obj_id").get<int64_t>()), *p});
      }
    }
  } catch (const std::exception& ex) {
    return Error{path + ": " + ex.what()};
  }
  return out;
}

Result<std::map<int, BopModelInfo>> read_models_info(const std::string& path) {
  Result<json> doc = read_json(path);
  if (!doc) return doc.error();
  if (!doc->is_object()) return Error{path + ": expected an object keyed by obj_id"};
  std::map<int, BopModelInfo> out;
  try {
    for (const auto& [key, e] : doc->items()) {
      const std::string what = path + ": obj " + key;
      Result<int> id = parse_id(key, path);
      if (!id) return id.error();
      if (!e.is_object()) return Error{what + ": entry must be an object"};
      BopModelInfo info;
      info.obj_id = *id;
      const char* keys[7] = {"diameter", "min_x", "min_y", "min_z", "size_x", "size_y", "size_z"};
      double v[7];
      for (int k = 0; k < 7; ++k) {
        Result<double> x = number(e, keys[k], what);
        if (!x) return x.error();
        v[k] = *x * 1e-3;
      }
      info.diameter = v[0];
      info.min = Eigen::Vector3d(v[1], v[2], v[3]);
      info.size = Eigen::Vector3d(v[4], v[5], v[6]);
      if (info.diameter < 0 || (info.size.array() < 0).any()) return Error{what + ": negative diameter or size"};
      out[*id] = info;
    }
  } catch (const std::exception& ex) {
    return Error{path + ": " + ex.what()};
  }
  return out;
}

Result<Frame> load_bop_frame(const BopDataset& dataset, int scene_id, int im_id) {
  const std::string dir = dataset.scene_dir(scene_id);
  Result<std::map<int, BopCameraEntry>> cams = read_scene_camera(dir + "/scene_camera.json");
  if (!cams) return cams.error();
  auto it = cams->find(im_id);
  if (it == cams->end()) return Error{dir + "/scene_camera.json: has no entry for image " + std::to_string(im_id)};
  const BopCameraEntry& entry = it->second;

  Frame f;
  f.camera = entry.camera;
  Result<DepthImage> depth = read_depth_png(dir + "/depth/" + id6(im_id) + ".png", entry.depth_scale);
  if (!depth) return depth.error();
  f.depth = std::move(*depth);
  f.camera.width = f.depth.width;
  f.camera.height = f.depth.height;

  // Colour: rgb/ (png or jpg), gray/ for grey-only datasets; none at all is a range-only frame.
  std::error_code ec;
  const bool has_rgb_dir = fs::is_directory(dir + "/rgb", ec), has_gray_dir = fs::is_directory(dir + "/gray", ec);
  if (has_rgb_dir || has_gray_dir) {
    const std::string folder = dir + (has_rgb_dir ? "/rgb/" : "/gray/") + id6(im_id);
    std::string color_path;
    for (const char* ext : {".png", ".jpg", ".jpeg", ".tif"})
      if (detail::file_exists(folder + ext)) {
        color_path = folder + ext;
        break;
      }
    if (color_path.empty()) return Error{folder + ".png: colour image does not exist (no .png or .jpg either)"};
    Result<ColorImage> color = read_color_image(color_path);
    if (!color) return color.error();
    if (color->width != f.depth.width || color->height != f.depth.height) {
      std::ostringstream os;
      os << color_path << ": colour image is " << color->width << "x" << color->height << " but the depth image is "
         << f.depth.width << "x" << f.depth.height;
      return Error{os.str()};
    }
    f.color = std::move(*color);
  }
  if (entry.camera.width > 0 && (entry.camera.width != f.depth.width || entry.camera.height != f.depth.height)) {
    std::ostringstream os;
    os << dir << "/depth/" << id6(im_id) << ".png: depth image is " << f.depth.width << "x" << f.depth.height
       << " but the camera says " << entry.camera.width << "x" << entry.camera.height;
    return Error{os.str()};
  }
  if (Status s = f.validate(); !s) return Error{dir + " image " + std::to_string(im_id) + ": " + s.message()};
  return f;
}

Result<Model> load_bop_model(const BopDataset& dataset, int obj_id) {
  return load_model_file(dataset.model_path(obj_id), obj_id);
}

}  // namespace hvs
