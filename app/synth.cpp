#include "app/synth.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <random>

namespace hvs::app {
namespace {

constexpr int32_t kTable = -1;  // instance id of table pixels (objects are 1..n, background 0)

/// Platform-independent random numbers: mt19937 is fully specified; the distributions are written out here
/// (std::normal_distribution differs between standard libraries).
class Rng {
 public:
  explicit Rng(uint32_t seed) : gen_(seed) {}
  double uniform() { return (gen_() >> 8) * (1.0 / 16777216.0); }  // [0, 1)
  double normal() {
    if (has_spare_) return has_spare_ = false, spare_;
    const double u1 = 1.0 - uniform(), u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1)), a = 2.0 * M_PI * u2;
    spare_ = r * std::sin(a), has_spare_ = true;
    return r * std::cos(a);
  }

 private:
  std::mt19937 gen_;
  double spare_ = 0;
  bool has_spare_ = false;
};

/// Smooth value noise in [0, 1] on a unit lattice (bilinear with smoothstep).
double value_noise(double x, double y, uint32_t salt) {
  auto lattice = [salt](long i, long j) {
    uint32_t h = static_cast<uint32_t>(i) * 73856093u ^ static_cast<uint32_t>(j) * 19349663u ^ salt * 83492791u;
    h ^= h >> 13, h *= 0x5bd1e995u, h ^= h >> 15;
    return (h & 0xffffff) / 16777215.0;
  };
  const double fx = std::floor(x), fy = std::floor(y);
  const long i = static_cast<long>(fx), j = static_cast<long>(fy);
  double sx = x - fx, sy = y - fy;
  sx = sx * sx * (3 - 2 * sx), sy = sy * sy * (3 - 2 * sy);
  const double a = lattice(i, j) + sx * (lattice(i + 1, j) - lattice(i, j));
  const double b = lattice(i, j + 1) + sx * (lattice(i + 1, j + 1) - lattice(i, j + 1));
  return a + sy * (b - a);
}

/// Light wood: grain lines along x that wander a little, darker rings, planks 0.15 m wide.
Rgba8 wood_at(const TableParams& t, double x, double y) {
  const double plank = std::floor((y - t.y0) / 0.15);
  const double wobble = 0.004 * (value_noise(x * 6, y * 6, 1) - 0.5) + 0.002 * std::sin(x * 9 + plank);
  const double grain = 0.5 + 0.5 * std::sin((y + wobble) * 2 * M_PI * 90 + 3 * value_noise(x * 3, plank, 2));
  const double tone = 0.88 + 0.12 * value_noise(x * 2.5, y * 2.5 + plank * 7, 3) - 0.06 * std::pow(grain, 3) -
                      0.05 * value_noise(plank * 3.3, 0.5, 4);
  const bool seam = std::abs((y - t.y0) - (plank + 0.5) * 0.15) > 0.0745;
  const double k = seam ? 0.55 : tone;
  auto c = [k](uint8_t v) { return static_cast<uint8_t>(std::clamp(v * k, 0.0, 255.0)); };
  return {c(t.wood.r), c(t.wood.g), c(t.wood.b), 255};
}

/// The table top drawn by ray casting into the view whose pose is T_view_world (z-test against `depth`).
void draw_table(const Camera& cam, const Pose& T_view_world, const TableParams& t, DepthImage& depth,
                Image<Rgba8>* albedo, Image<int32_t>* instance) {
  const Pose T_world_view = T_view_world.inverse();
  const Eigen::Vector3d C = T_world_view.t;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d d = T_world_view.R * Eigen::Vector3d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1);
      if (std::abs(d.z()) < 1e-12) continue;
      const double s = -C.z() / d.z();  // ray parameter = camera-frame Z, since the ray has z = 1
      if (!(s > 0)) continue;
      const Eigen::Vector3d P = C + s * d;
      if (P.x() < t.x0 || P.x() > t.x1 || P.y() < t.y0 || P.y() > t.y1) continue;
      float& z = depth.at(u, v);
      if (z != 0 && z <= s) continue;
      z = static_cast<float>(s);
      if (albedo) albedo->at(u, v) = wood_at(t, P.x(), P.y());
      if (instance) instance->at(u, v) = kTable;
    }
}

struct View {
  DepthImage depth;
  Image<Rgba8> albedo;
  Image<int32_t> instance;
};

/// Objects and table seen from a camera at pose T_view_cam relative to the main camera.
Result<View> render_view(Renderer& renderer, const Camera& cam, const Pose& T_view_cam,
                         const std::vector<Hypothesis>& objects, const std::optional<Pose>& T_cam_world,
                         const std::optional<TableParams>& table) {
  std::vector<Hypothesis> moved = objects;
  for (Hypothesis& h : moved) h.T_cam_model = T_view_cam * h.T_cam_model;
  View view;
  if (!moved.empty()) {
    Result<FullFrameRender> r = renderer.render_full(cam, moved);
    if (!r) return r.error();
    view.depth = std::move(r->depth);
    view.albedo = std::move(r->color);
    view.instance = std::move(r->instance);
  } else {
    view.depth = DepthImage(cam.width, cam.height);
    view.albedo = Image<Rgba8>(cam.width, cam.height);
    view.instance = Image<int32_t>(cam.width, cam.height);
  }
  if (T_cam_world && table) draw_table(cam, T_view_cam * *T_cam_world, *table, view.depth, &view.albedo, &view.instance);
  return view;
}

Eigen::Vector3d back_project(const Camera& c, int u, int v, double z) {
  return {(u - c.cx) / c.fx * z, (v - c.cy) / c.fy * z, z};
}

/// Pixels of the main view (depth `depth`) that a second view at T_view_cam, whose depth is `other`, also sees.
Image<uint8_t> seen_from(const Camera& cam, const DepthImage& depth, const Camera& cam_v, const Pose& T_view_cam,
                         const DepthImage& other) {
  Image<uint8_t> seen(cam.width, cam.height, 1);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const float z = depth.at(u, v);
      if (z <= 0) continue;
      const Eigen::Vector3d p = T_view_cam * back_project(cam, u, v, z);
      if (p.z() <= 0) continue;
      const int uu = static_cast<int>(std::lround(cam_v.fx * p.x() / p.z() + cam_v.cx));
      const int vv = static_cast<int>(std::lround(cam_v.fy * p.y() / p.z() + cam_v.cy));
      if (uu < 0 || vv < 0 || uu >= cam_v.width || vv >= cam_v.height) continue;
      const float d = other.at(uu, vv);
      if (d > 0 && p.z() > d + 0.004 + 0.01 * d) seen.at(u, v) = 0;
    }
  return seen;
}

/// Unit normals of the main view from its noise-free depth (neighbours of the same surface only), facing the camera.
Image<Eigen::Vector3f> normals_of(const Camera& cam, const View& view, double jump) {
  Image<Eigen::Vector3f> n(cam.width, cam.height, Eigen::Vector3f::Zero());
  auto same = [&](int u, int v, int uu, int vv) {
    if (uu < 0 || vv < 0 || uu >= cam.width || vv >= cam.height) return false;
    const float a = view.depth.at(u, v), b = view.depth.at(uu, vv);
    return b > 0 && view.instance.at(u, v) == view.instance.at(uu, vv) && std::abs(a - b) < jump;
  };
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const float z = view.depth.at(u, v);
      if (z <= 0) continue;
      auto point = [&](int uu, int vv) { return back_project(cam, uu, vv, view.depth.at(uu, vv)); };
      const Eigen::Vector3d p = point(u, v);
      const bool l = same(u, v, u - 1, v), r = same(u, v, u + 1, v), t = same(u, v, u, v - 1), b = same(u, v, u, v + 1);
      if (!(l || r) || !(t || b)) continue;
      const Eigen::Vector3d dx = (r ? point(u + 1, v) : p) - (l ? point(u - 1, v) : p);
      const Eigen::Vector3d dy = (b ? point(u, v + 1) : p) - (t ? point(u, v - 1) : p);
      Eigen::Vector3d nn = dx.cross(dy);
      if (nn.norm() < 1e-12) continue;
      nn.normalize();
      if (nn.dot(p) > 0) nn = -nn;
      n.at(u, v) = nn.cast<float>();
    }
  return n;
}

/// T_cam_world of an OpenCV camera at `eye` looking at `target`, world Z up.
Pose look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitX();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R_world_cam;
  R_world_cam << x, y, z;
  return Pose{R_world_cam.transpose(), -(R_world_cam.transpose() * eye)};
}

}  // namespace

Result<Frame> synthesize_frame(Renderer& renderer, const Camera& camera, const std::vector<Hypothesis>& objects,
                               const std::optional<Pose>& T_cam_world, const std::optional<TableParams>& table,
                               const Eigen::Vector3d& light_world, const SensorParams& params) {
  if (Status s = camera.validate(); !s) return s.error();
  const int W = camera.width, H = camera.height;
  Rng rng(params.seed);

  Result<View> main = render_view(renderer, camera, Pose{}, objects, T_cam_world, table);
  if (!main) return main.error();
  const View& view = *main;
  const Image<Eigen::Vector3f> normal = normals_of(camera, view, params.edge_jump_m);

  // Cast shadows: the scene seen from the light (a wide camera looking at the world origin).
  const Eigen::Vector3d light_cam = T_cam_world ? (*T_cam_world * light_world) : Eigen::Vector3d::Zero();
  Image<float> lit(W, H, 1.0f);
  if (T_cam_world) {
    const Pose T_light_world = look_at(light_world, Eigen::Vector3d::Zero());
    const Pose T_light_cam = T_light_world * T_cam_world->inverse();
    const Camera cam_l{600, 600, 511.5, 511.5, 1024, 1024};
    Result<View> from_light = render_view(renderer, cam_l, T_light_cam, objects, T_cam_world, table);
    if (!from_light) return from_light.error();
    const Image<uint8_t> seen = seen_from(camera, view.depth, cam_l, T_light_cam, from_light->depth);
    cv::Mat m(H, W, CV_32F);
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) m.at<float>(v, u) = seen.at(u, v) ? 1.0f : 0.0f;
    cv::GaussianBlur(m, m, cv::Size(0, 0), 1.5);
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) lit.at(u, v) = m.at<float>(v, u);
  }

  // Colour: albedo x (ambient + diffuse x shadow) x vignetting, blurred, plus noise.
  cv::Mat rgb(H, W, CV_32FC3, cv::Scalar(38, 40, 44));
  const double half_diag = std::hypot(W / 2.0, H / 2.0);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const float z = view.depth.at(u, v);
      const double r = std::hypot(u - W / 2.0, v - H / 2.0) / half_diag;
      const double vig = 1.0 - params.vignetting * r * r;
      cv::Vec3f& px = rgb.at<cv::Vec3f>(v, u);
      if (z <= 0) {
        px *= static_cast<float>(vig);
        continue;
      }
      const Eigen::Vector3d p = back_project(camera, u, v, z);
      Eigen::Vector3d n = normal.at(u, v).cast<double>();
      if (n.squaredNorm() == 0) n = -p.normalized();
      const double diffuse = std::max(0.0, n.dot((light_cam - p).normalized()));
      const double shade = (params.light_ambient + (1 - params.light_ambient) * diffuse * lit.at(u, v)) * vig;
      const Rgba8 a = view.albedo.at(u, v);
      px = cv::Vec3f(static_cast<float>(a.r * shade), static_cast<float>(a.g * shade), static_cast<float>(a.b * shade));
    }
  if (params.blur_sigma_px > 0) cv::GaussianBlur(rgb, rgb, cv::Size(0, 0), params.blur_sigma_px);
  Frame frame;
  frame.camera = camera;
  frame.color = ColorImage(W, H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const cv::Vec3f px = rgb.at<cv::Vec3f>(v, u);
      auto q = [&](float c) {
        return static_cast<uint8_t>(std::clamp(std::lround(c + params.color_sigma * rng.normal()), 0L, 255L));
      };
      frame.color.at(u, v) = {q(px[0]), q(px[1]), q(px[2])};
    }

  // Depth: what the projector does not reach has no depth (its view, offset along +x, widened to cover ours).
  const int margin = 200;
  const Camera cam_p{camera.fx, camera.fy, camera.cx + margin, camera.cy, W + 2 * margin, H};
  const Pose T_proj_cam{Eigen::Matrix3d::Identity(), Eigen::Vector3d(-params.projector_baseline_m, 0, 0)};
  Result<View> from_projector = render_view(renderer, cam_p, T_proj_cam, objects, T_cam_world, table);
  if (!from_projector) return from_projector.error();
  const Image<uint8_t> projected = seen_from(camera, view.depth, cam_p, T_proj_cam, from_projector->depth);

  const double cos_grazing = std::cos(params.grazing_deg * M_PI / 180.0);
  frame.depth = DepthImage(W, H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const float z = view.depth.at(u, v);
      const double noise = rng.normal(), drop = rng.uniform(), edge_draw = rng.uniform();
      if (z <= 0 || !projected.at(u, v)) continue;
      bool edge = false;
      for (int dv = -1; dv <= 1 && !edge; ++dv)
        for (int du = -1; du <= 1 && !edge; ++du) {
          const int uu = u + du, vv = v + dv;
          if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
          const float o = view.depth.at(uu, vv);
          edge = o <= 0 || std::abs(o - z) > params.edge_jump_m;
        }
      if (edge && edge_draw < params.edge_dropout) continue;
      const Eigen::Vector3d p = back_project(camera, u, v, z);
      const Eigen::Vector3f n = normal.at(u, v);
      if (n.squaredNorm() > 0 && -n.cast<double>().dot(p.normalized()) < cos_grazing) continue;
      if (drop < params.dropout) continue;
      const double sigma = params.depth_sigma_m * (z / 0.5) * (z / 0.5);
      const double zn = std::round((z + sigma * noise) / params.depth_step_m) * params.depth_step_m;
      frame.depth.at(u, v) = static_cast<float>(std::max(0.0, zn));
    }
  for (int k = 0; k < params.holes; ++k) {  // elliptic holes
    const double cu = rng.uniform() * W, cv = rng.uniform() * H, a = 2 + 6 * rng.uniform(), b = 2 + 4 * rng.uniform();
    const double th = rng.uniform() * M_PI, c = std::cos(th), s = std::sin(th);
    for (int v = std::max(0, static_cast<int>(cv - a - 1)); v < std::min(H, static_cast<int>(cv + a + 2)); ++v)
      for (int u = std::max(0, static_cast<int>(cu - a - 1)); u < std::min(W, static_cast<int>(cu + a + 2)); ++u) {
        const double x = (u - cu) * c + (v - cv) * s, y = -(u - cu) * s + (v - cv) * c;
        if ((x * x) / (a * a) + (y * y) / (b * b) <= 1) frame.depth.at(u, v) = 0;
      }
  }
  if (Status s = frame.validate(); !s) return s.error();
  return frame;
}

}  // namespace hvs::app
