#include "verify/sites.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <opencv2/imgproc.hpp>

#include "render/cpu_renderer.hpp"

namespace hvs {
namespace {

constexpr int kMinSites = 3;          // single-view corners are used only to reach this many sites
constexpr int kPerView = 60;          // strongest corners kept per view
constexpr int kFlatRadius = 4;        // the (2r+1)^2 neighbourhood must lie on the model without a depth jump [px]
constexpr double kMaxDepthSpan = 0.08;  // largest depth range in that neighbourhood, fraction of the diameter
constexpr double kMinFacing = 0.3;    // |cos| between the surface normal and the view ray
constexpr int kMatchRadius = 2;       // a corner within this many px in another view supports a candidate [px]

struct View {
  Pose T_cam_model;
  Eigen::Vector3d eye;  // camera centre, model frame
  FullFrameRender render;
  cv::Mat response;     // CV_32F corner response
};

struct Candidate {
  Eigen::Vector3d position;  // model frame
  float response = 0;
  int view = 0, u = 0, v = 0;
  int support = 0;           // views in which it is visible and a corner
  int vertex = -1;           // nearest vertex
};

/// Camera at `eye` looking at `target`, x right and y down in the image (OpenCV).
Pose look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d up = std::abs(z.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d y = -(up - up.dot(z) * z).normalized();
  const Eigen::Vector3d x = y.cross(z);
  Pose p;
  p.R.row(0) = x.transpose();
  p.R.row(1) = y.transpose();
  p.R.row(2) = z.transpose();
  p.t = -(p.R * eye);
  return p;
}

/// `n` unit directions spread evenly over the sphere (Fibonacci lattice).
std::vector<Eigen::Vector3d> sphere_directions(int n) {
  std::vector<Eigen::Vector3d> dirs;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n, r = std::sqrt(std::max(0.0, 1.0 - z * z));
    dirs.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return dirs;
}

/// The 9x9 neighbourhood of (u, v) lies on the model and its depth spans less than max_span.
bool on_smooth_surface(const DepthImage& depth, int u, int v, double max_span) {
  float lo = std::numeric_limits<float>::max(), hi = 0;
  for (int y = v - kFlatRadius; y <= v + kFlatRadius; ++y)
    for (int x = u - kFlatRadius; x <= u + kFlatRadius; ++x) {
      if (x < 0 || y < 0 || x >= depth.width || y >= depth.height) return false;
      const float d = depth.at(x, y);
      if (d == 0) return false;
      lo = std::min(lo, d), hi = std::max(hi, d);
    }
  return hi - lo < max_span;
}

/// Nearest vertex to p. Among vertices at the same place (hard edges), the one whose tangent plane holds p
/// (the face p lies on), then the one facing `eye`.
int nearest_vertex(const Model& m, const Eigen::Vector3d& p, const Eigen::Vector3d& eye) {
  double best_d = std::numeric_limits<double>::max();
  for (const Eigen::Vector3f& q : m.positions) best_d = std::min(best_d, (q.cast<double>() - p).squaredNorm());
  int best = -1;
  double best_plane = std::numeric_limits<double>::max(), best_facing = -2;
  for (size_t i = 0; i < m.positions.size(); ++i) {
    const Eigen::Vector3d q = m.positions[i].cast<double>();
    if ((q - p).squaredNorm() > best_d * (1 + 1e-9) + 1e-14) continue;
    const Eigen::Vector3d n = m.normals[i].cast<double>();
    const double plane = std::abs(n.dot(p - q)), facing = n.dot((eye - q).normalized());
    if (plane < best_plane - 1e-7 || (plane <= best_plane + 1e-7 && facing > best_facing)) {
      best = static_cast<int>(i), best_plane = std::min(best_plane, plane), best_facing = facing;
    }
  }
  return best;
}

/// Renders the views and their corner responses.
std::vector<View> render_views(const Model& model, const SiteSelectionParams& params, const Camera& camera,
                               double distance) {
  Model copy = model;
  copy.id = 1;
  copy.sites.clear();
  RenderModelLibrary lib;
  LodParams lod;
  lod.max_levels = 1;
  if (!lib.add(copy, lod)) return {};
  RenderParams rp;
  rp.use_lod = false;
  CpuRenderer renderer(lib, rp);
  std::vector<View> views;
  for (const Eigen::Vector3d& dir : sphere_directions(params.views)) {
    View view;
    view.eye = model.obb.center + distance * dir;
    view.T_cam_model = look_at(view.eye, model.obb.center);
    auto full = renderer.render_full(camera, {Hypothesis{1, view.T_cam_model, 0}});
    if (!full) return {};
    view.render = std::move(*full);
    cv::Mat intensity(camera.height, camera.width, CV_32F, cv::Scalar(0));
    for (int v = 0; v < camera.height; ++v)
      for (int u = 0; u < camera.width; ++u) {
        const Rgba8 c = view.render.color.at(u, v);
        if (c.a) intensity.at<float>(v, u) = (0.299f * c.r + 0.587f * c.g + 0.114f * c.b) / 255.0f;
      }
    cv::cornerMinEigenVal(intensity, view.response, 5, 3, cv::BORDER_REPLICATE);
    views.push_back(std::move(view));
  }
  return views;
}

/// Strong local maxima of the response on smooth, camera-facing surface, back-projected to the model frame.
std::vector<Candidate> view_candidates(const Model& model, const View& view, int index, const Camera& camera,
                                       const SiteSelectionParams& params) {
  cv::Mat dilated;
  cv::dilate(view.response, dilated, cv::Mat::ones(7, 7, CV_8U));
  std::vector<Candidate> out;
  const double span = kMaxDepthSpan * model.diameter;
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      const float r = view.response.at<float>(v, u);
      if (r < params.min_response || r < dilated.at<float>(v, u)) continue;
      if (!on_smooth_surface(view.render.depth, u, v, span)) continue;
      const double z = view.render.depth.at(u, v);
      const Eigen::Vector3d p_cam((u - camera.cx) * z / camera.fx, (v - camera.cy) * z / camera.fy, z);
      Candidate c;
      c.position = view.T_cam_model.inverse() * p_cam;
      c.response = r;
      c.view = index, c.u = u, c.v = v;
      out.push_back(c);
    }
  std::stable_sort(out.begin(), out.end(), [](const Candidate& a, const Candidate& b) { return a.response > b.response; });
  if (out.size() > static_cast<size_t>(kPerView)) out.resize(kPerView);
  return out;
}

/// Views in which the point is visible (rendered depth agrees) and a corner lies within kMatchRadius.
int count_support(const Eigen::Vector3d& p, const std::vector<View>& views, const Camera& camera, double tol,
                  float min_response) {
  int support = 0;
  for (const View& view : views) {
    const Eigen::Vector3d q = view.T_cam_model * p;
    if (q.z() <= 0) continue;
    const int u = static_cast<int>(std::floor(camera.fx * q.x() / q.z() + camera.cx + 0.5));
    const int v = static_cast<int>(std::floor(camera.fy * q.y() / q.z() + camera.cy + 0.5));
    if (u < 0 || v < 0 || u >= camera.width || v >= camera.height) continue;
    const float d = view.render.depth.at(u, v);
    if (d == 0 || std::abs(d - q.z()) > tol) continue;
    float best = 0;
    for (int y = std::max(0, v - kMatchRadius); y <= std::min(camera.height - 1, v + kMatchRadius); ++y)
      for (int x = std::max(0, u - kMatchRadius); x <= std::min(camera.width - 1, u + kMatchRadius); ++x)
        best = std::max(best, view.response.at<float>(y, x));
    support += best >= min_response;
  }
  return support;
}

}  // namespace

Status SiteSelectionParams::validate() const {
  auto bad = [](const std::string& what) { return Status(Error{"SiteSelectionParams: " + what}); };
  if (max_sites < 0 || max_sites > 64) return bad("max_sites must be in [0, 64] (got " + std::to_string(max_sites) + ")");
  if (views < 1 || views > 256) return bad("views must be in [1, 256] (got " + std::to_string(views) + ")");
  if (image_px < 32 || image_px > 2048)
    return bad("image_px must be in [32, 2048] (got " + std::to_string(image_px) + ")");
  if (!(min_separation >= 0 && min_separation <= 1))
    return bad("min_separation must be in [0, 1] (got " + std::to_string(min_separation) + ")");
  if (!(min_response > 0) || !std::isfinite(min_response))
    return bad("min_response must be finite and > 0 (got " + std::to_string(min_response) + ")");
  return {};
}

std::vector<CorrelationSite> select_sites(const Model& model, const SiteSelectionParams& params) {
  if (!params.validate() || !model.has_photometric() || model.positions.empty() || params.max_sites == 0) return {};
  if (model.normals.size() != model.positions.size() || !(model.diameter > 0)) return {};
  double radius = 0;
  for (const Eigen::Vector3f& p : model.positions)
    radius = std::max(radius, (p.cast<double>() - model.obb.center).norm());
  // The bounding sphere seen from 2.5 radii fills ~95 % of the image side.
  const double distance = 2.5 * radius;
  const double f = 0.95 * (params.image_px / 2.0) / std::tan(std::asin(1.0 / 2.5));
  const double c = (params.image_px - 1) / 2.0;
  const Camera camera{f, f, c, c, params.image_px, params.image_px};

  const std::vector<View> views = render_views(model, params, camera, distance);
  if (views.empty()) return {};
  std::vector<Candidate> candidates;
  for (size_t i = 0; i < views.size(); ++i)
    for (Candidate& cand : view_candidates(model, views[i], static_cast<int>(i), camera, params)) {
      cand.vertex = nearest_vertex(model, cand.position, views[i].eye);
      const Eigen::Vector3d n = model.normals[cand.vertex].cast<double>();
      const Eigen::Vector3d ray = (views[i].eye - cand.position).normalized();
      if (std::abs(n.dot(ray)) < kMinFacing) continue;
      cand.support = count_support(cand.position, views, camera, 0.01 * model.diameter,
                                   static_cast<float>(params.min_response));
      candidates.push_back(cand);
    }
  // Seen from several views first, then by response; ties in view/pixel order (deterministic).
  std::stable_sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    const bool ma = a.support >= 2, mb = b.support >= 2;
    if (ma != mb) return ma;
    return a.response > b.response;
  });

  const double min_dist = params.min_separation * model.diameter;
  std::vector<CorrelationSite> sites;
  for (const Candidate& cand : candidates) {
    if (static_cast<int>(sites.size()) >= params.max_sites) break;
    if (cand.support < 2 && static_cast<int>(sites.size()) >= kMinSites) break;
    const Eigen::Vector3f p = cand.position.cast<float>();
    const bool far_enough = std::all_of(sites.begin(), sites.end(), [&](const CorrelationSite& s) {
      return (s.position - p).norm() >= min_dist;
    });
    if (!far_enough) continue;
    CorrelationSite site;
    site.position = p;
    site.normal = model.normals[cand.vertex].normalized();
    site.name = "auto_" + std::to_string(sites.size());
    sites.push_back(site);
  }
  return sites;
}

Result<int> prepare_models_for_verification(std::vector<Model>& models, const SiteSelectionParams& params) {
  if (Status s = params.validate(); !s) return s.error();
  int given = 0;
  for (Model& m : models) {
    if (!m.sites.empty() || !m.has_photometric() || (params.textured_models_only && m.texture.empty())) continue;
    m.sites = select_sites(m, params);
    given += !m.sites.empty();
  }
  return given;
}

}  // namespace hvs
