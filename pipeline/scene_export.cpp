#include "pipeline/scene_export.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "core/glb_writer.hpp"
#include "core/model_files.hpp"

namespace hvs::pipeline {
namespace {

Eigen::Matrix4d flip() {
  Eigen::Matrix4d f = Eigen::Matrix4d::Identity();
  f(1, 1) = f(2, 2) = -1;
  return f;
}

Eigen::Matrix4d matrix_of(const Pose& T) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = T.R;
  m.topRightCorner<3, 1>() = T.t;
  return m;
}

/// The model as one primitive (triangles or points) and its material.
Status add_model(GlbDocument& d, const Model& m, const std::string& name) {
  GlbMaterial mat;
  mat.name = name;
  mat.base_color_linear = {srgb_to_linear(m.base_color.r), srgb_to_linear(m.base_color.g),
                           srgb_to_linear(m.base_color.b), m.base_color.a / 255.0};
  if (!m.texture.empty()) {
    cv::Mat rgba(m.texture.height, m.texture.width, CV_8UC4, const_cast<Rgba8*>(m.texture.data.data())), bgra;
    cv::cvtColor(rgba, bgra, cv::COLOR_RGBA2BGRA);
    std::vector<uint8_t> png;
    if (!cv::imencode(".png", bgra, png)) return Error{"model " + name + ": cannot encode its texture as PNG"};
    mat.image = static_cast<int>(d.png_images.size());
    d.png_images.push_back(std::move(png));
  }
  if (m.kind == ModelKind::PointSet) mat.unlit = true;
  const int material = static_cast<int>(d.materials.size());
  d.materials.push_back(mat);
  GlbPrimitive p;
  p.positions = m.positions;
  p.normals = m.normals;
  p.colors = m.colors;
  if (!m.texture.empty()) p.uvs = m.uvs;
  p.indices = m.indices;
  p.points = m.kind == ModelKind::PointSet;
  p.material = material;
  d.meshes.push_back({name, {std::move(p)}, nullptr});
  return {};
}

}  // namespace

std::vector<ExportObject> accepted_objects(const std::vector<HypothesisResult>& results,
                                           const std::function<const Model*(int)>& model_of,
                                           const ExportNaming& naming, bool scene_search) {
  std::vector<ExportObject> out;
  for (size_t rank = 0; rank < results.size(); ++rank) {
    const HypothesisResult& r = results[rank];
    if (!r.verdict.accepted) continue;
    const Model* m = model_of(r.hypothesis.model_id);
    if (!m) continue;
    const int id = naming.id ? naming.id(r) : static_cast<int>(r.index);
    nlohmann::json ex = {{naming.key, id},
                         {"rank", rank},
                         {"obj_id", r.hypothesis.model_id},
                         {"class_id", model_file_stem(r.hypothesis.model_id)},
                         {"verdict", "accepted"},
                         {"score", r.verdict.score},
                         {"inlier_fraction", r.verdict.inlier_fraction},
                         {"conflict_fraction", r.verdict.conflict_fraction}};
    if (scene_search) ex["marginal"] = r.marginal;
    if (naming.more) naming.more(r, ex);
    out.push_back({m, r.hypothesis.T_cam_model,
                   "obj_" + std::to_string(r.hypothesis.model_id) + "_" + naming.key + "_" + std::to_string(id),
                   std::move(ex)});
  }
  return out;
}

Pose pose_from_exported(const Eigen::Matrix4d& global) {
  const Eigen::Matrix4d m = flip() * global;
  Pose p;
  p.R = m.topLeftCorner<3, 3>();
  p.t = m.topRightCorner<3, 1>();
  return p;
}

Result<std::vector<uint8_t>> encode_scene_glb(const Frame& frame, const std::vector<ExportObject>& objects,
                                              const nlohmann::json& scene_extras, const SceneExportParams& params) {
  if (Status s = frame.camera.validate(); !s) return s.error();
  GlbDocument d;
  d.generator = "hvs";
  GlbNode root;
  root.name = "hvs_camera_frame";
  root.matrix = flip();
  root.extras = {{"hvs", {{"frame", "OpenCV camera frame (x right, y down, z forward), metres"}}}};
  d.nodes.push_back(root);
  d.roots = {0};
  auto child = [&](GlbNode n) {
    d.nodes.push_back(std::move(n));
    const int i = static_cast<int>(d.nodes.size()) - 1;
    d.nodes[0].children.push_back(i);
    return i;
  };

  const Camera& c = frame.camera;
  GlbCamera cam;
  cam.name = "camera";
  cam.yfov = 2.0 * std::atan(c.height / (2.0 * c.fy));
  cam.aspect_ratio = (c.width / c.fx) / (c.height / c.fy);
  cam.znear = 0.01;
  cam.zfar = 100;
  d.cameras.push_back(cam);
  GlbNode cn;
  cn.name = "camera";
  cn.camera = 0;
  cn.matrix = flip();
  cn.extras = {{"hvs", {{"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx}, {"cy", c.cy}, {"width", c.width}, {"height", c.height}}}};
  child(cn);

  std::map<const Model*, int> mesh_of;
  for (size_t i = 0; i < objects.size(); ++i) {
    const ExportObject& o = objects[i];
    if (!o.model) return Error{"scene export: object " + std::to_string(i) + " has no model"};
    if (!o.T_cam_model.R.allFinite() || !o.T_cam_model.t.allFinite())
      return Error{"scene export: object " + std::to_string(i) + " (" + o.name + ") has a non-finite pose"};
    auto it = mesh_of.find(o.model);
    if (it == mesh_of.end()) {
      const std::string name = o.model->name.empty() ? "obj_" + std::to_string(o.model->id) : o.model->name;
      if (Status s = add_model(d, *o.model, name); !s) return s.error();
      it = mesh_of.emplace(o.model, static_cast<int>(d.meshes.size()) - 1).first;
    }
    GlbNode n;
    n.name = o.name;
    n.mesh = it->second;
    n.matrix = matrix_of(o.T_cam_model);
    if (!o.extras.is_null()) n.extras = {{"hvs", o.extras}};
    child(n);
  }

  if (params.points && !frame.depth.data.empty()) {
    const long valid = std::count_if(frame.depth.data.begin(), frame.depth.data.end(), [](float z) { return z > 0; });
    int step = 1;
    while (params.max_points > 0 && valid / (static_cast<long>(step) * step) > params.max_points) ++step;
    GlbPrimitive pts;
    pts.points = true;
    const bool colour = !frame.color.empty();
    for (int v = 0; v < c.height; v += step)
      for (int u = 0; u < c.width; u += step) {
        const float z = frame.depth.at(u, v);
        if (!(z > 0) || !std::isfinite(z)) continue;
        pts.positions.emplace_back(static_cast<float>((u - c.cx) / c.fx * z), static_cast<float>((v - c.cy) / c.fy * z), z);
        const Rgb8 col = colour ? frame.color.at(u, v) : Rgb8{200, 200, 200};
        pts.colors.push_back({col.r, col.g, col.b, 255});
      }
    if (!pts.positions.empty()) {
      GlbMaterial mat;
      mat.name = "observed_points";
      mat.unlit = true;
      pts.material = static_cast<int>(d.materials.size());
      d.materials.push_back(mat);
      d.meshes.push_back({"observed_points", {std::move(pts)}, nullptr});
      GlbNode pn;
      pn.name = "observed_points";
      pn.mesh = static_cast<int>(d.meshes.size()) - 1;
      pn.extras = {{"hvs", {{"decimation_px", step}}}};
      child(pn);
    }
  }
  d.scene_extras = scene_extras.is_null() ? nlohmann::json(nullptr) : nlohmann::json{{"hvs", scene_extras}};
  return encode_glb(d);
}

Result<std::vector<uint8_t>> encode_model_glb(const Model& model) {
  GlbDocument d;
  d.generator = "hvs";
  const std::string name = model.name.empty() ? "obj_" + std::to_string(model.id) : model.name;
  if (Status s = add_model(d, model, name); !s) return s.error();
  GlbNode n;
  n.name = name;
  n.mesh = 0;
  d.nodes.push_back(n);
  d.roots = {0};
  return encode_glb(d);
}

}  // namespace hvs::pipeline
