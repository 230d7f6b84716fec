// hvs_make_assets OUT_DIR: writes the demo models described in assets/README.md as glTF 2.0 binaries.
//
// The three parts of a tape dispenser (base, tape roller, cover) and a box with a printed label. Model frame:
// metres, origin at the bounding-box centre, Z up (as BOP models); the dispenser parts share one layout (length
// along x, width and the roller axle along y). Everything is computed here; reruns give byte-identical files.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "tools/glb_writer.hpp"
#include "tools/mesh_shapes.hpp"

namespace hvs::tools {
namespace {

constexpr double kCm = 0.01;

struct Site {
  Eigen::Vector3d position;  ///< [m]
  Eigen::Vector3d normal;    ///< outward
  std::string name;
};

/// A part under construction: meshes (one primitive each), their sRGB colours, and correlation sites.
struct Part {
  std::string file;
  std::vector<Mesh> meshes;
  std::vector<std::array<uint8_t, 3>> colors;  ///< sRGB of each mesh's material
  std::vector<bool> textured;                  ///< mesh uses png 0 as baseColorTexture (with TEXCOORD_0)
  std::vector<uint8_t> png;
  std::vector<Site> sites;
};

GlbMaterial material(const std::string& name, const std::array<uint8_t, 3>& srgb, int image) {
  GlbMaterial m;
  m.name = name;
  m.base_color_linear = {srgb_to_linear(srgb[0]), srgb_to_linear(srgb[1]), srgb_to_linear(srgb[2]), 1.0};
  m.image = image;
  return m;
}

/// Moves the part so that its bounding-box centre is the origin; returns the size [m].
Eigen::Vector3d center(Part& p) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
  for (const Mesh& m : p.meshes)
    for (const Eigen::Vector3f& x : m.positions) lo = lo.cwiseMin(x.cast<double>()), hi = hi.cwiseMax(x.cast<double>());
  const Eigen::Vector3d c = 0.5 * (lo + hi);
  for (Mesh& m : p.meshes) m.translate(-c);
  for (Site& s : p.sites) s.position -= c;
  return hi - lo;
}

GlbAsset to_glb(const Part& p) {
  GlbAsset a;
  a.name = p.file.substr(0, p.file.find('.'));
  if (!p.png.empty()) a.png_images.push_back(p.png);
  for (size_t i = 0; i < p.meshes.size(); ++i) {
    const Mesh& m = p.meshes[i];
    a.materials.push_back(material(a.name + "_" + std::to_string(i), p.colors[i], p.textured[i] ? 0 : -1));
    GlbPrimitive prim;
    prim.positions = m.positions;
    prim.normals = m.normals;
    if (p.textured[i]) prim.uvs = m.uvs;
    prim.indices = m.indices;
    prim.material = static_cast<int>(i);
    a.primitives.push_back(std::move(prim));
  }
  nlohmann::json sites = nlohmann::json::array();
  for (const Site& s : p.sites) {
    const Eigen::Vector3f x = s.position.cast<float>(), n = s.normal.normalized().cast<float>();
    sites.push_back({{"name", s.name},
                     {"position", std::vector<float>{x.x(), x.y(), x.z()}},
                     {"normal", std::vector<float>{n.x(), n.y(), n.z()}}});
  }
  a.mesh_extras = nlohmann::json::object();
  a.mesh_extras["hvs_sites"] = sites;
  return a;
}

std::vector<Eigen::Vector2d> cm(std::vector<Eigen::Vector2d> pts) {
  for (auto& p : pts) p *= kCm;
  return pts;
}

// Base: a heavy block, 12.5 x 5.5 x 4.5 cm, with a low front deck, a ramp, and the cradle (a trapezoid slot
// across the top) that holds the roller's axle. Side profile in (x, z), extruded across y.
Part make_base() {
  Part p{"tape_dispenser_base.glb", {}, {{150, 28, 36}}, {false}, {}, {}};
  const auto profile = cm({{-6.25, 0},  {6.25, 0},  {6.25, 1.8},  {4.0, 1.8},   {2.6, 4.5},   {1.5, 4.5},
                           {0.8, 3.2},  {-0.8, 3.2}, {-1.5, 4.5}, {-5.4, 4.5}, {-6.25, 3.6}});
  p.meshes.push_back(extrude_xz(profile, -2.75 * kCm, 2.75 * kCm));
  p.sites = {{Eigen::Vector3d(0, 0, 3.2 * kCm), {0, 0, 1}, "cradle_floor"},
             {Eigen::Vector3d(-0.8 * kCm, 0, 3.2 * kCm), {1, 0, 1}, "cradle_rear_corner"},
             {Eigen::Vector3d(0.8 * kCm, 0, 3.2 * kCm), {-1, 0, 1}, "cradle_front_corner"},
             {Eigen::Vector3d(4.0 * kCm, 0, 1.8 * kCm), {0.5, 0, 1}, "ramp_foot"},
             {Eigen::Vector3d(2.6 * kCm, 0, 4.5 * kCm), {0.5, 0, 1}, "ramp_top"}};
  return p;
}

// Roller: a tape roll on a hub. Revolved (r, y) profile: hub r 0.6..2.5 cm, 2.6 cm wide, with the axle hole;
// tape ring r 2.5..4.0 cm, 2.0 cm wide. Axle along y.
Part make_roller() {
  Part p{"tape_dispenser_roller.glb", {}, {{225, 225, 218}, {236, 168, 38}}, {false, false}, {}, {}};
  const auto profile = cm({{0.6, -1.3}, {2.5, -1.3}, {2.5, -1.0}, {4.0, -1.0}, {4.0, 1.0}, {2.5, 1.0}, {2.5, 1.3},
                           {0.6, 1.3}});
  p.meshes = revolve_y(profile, 64, {0, 0, 1, 1, 1, 0, 0, 0});  // band 1 = the tape ring
  p.sites = {{Eigen::Vector3d(0.6 * kCm, -1.3 * kCm, 0), {0, -1, 0}, "axle_hole_edge"},
             {Eigen::Vector3d(2.5 * kCm, -1.0 * kCm, 0), {0, -1, 0}, "tape_inner_edge"},
             {Eigen::Vector3d(0, 0, 4.0 * kCm), {0, 0, 1}, "tape_top"}};
  return p;
}

// Cover: a 3.5 mm thick arched shell over the roll (radius 4.6 cm, from 20 to 165 degrees) ending at the front in
// a wedge lip whose sharp edge is the tape cutter. Profile in (x, z), extruded across y (6 cm).
Part make_cover() {
  Part p{"tape_dispenser_cover.glb", {}, {{40, 85, 160}}, {false}, {}, {}};
  const double ro = 4.6, ri = 4.25, a0 = 20 * M_PI / 180, a1 = 165 * M_PI / 180;
  const int steps = 24;
  std::vector<Eigen::Vector2d> profile;
  std::vector<bool> smooth;
  for (int i = 0; i <= steps; ++i) {  // outer arc, rear to front
    const double a = a1 + (a0 - a1) * i / steps;
    profile.emplace_back(ro * std::cos(a), ro * std::sin(a));
    smooth.push_back(i > 0 && i < steps);
  }
  profile.emplace_back(5.6, 0.2);  // cutting edge
  smooth.push_back(false);
  for (int i = 0; i <= steps; ++i) {  // inner arc, front to rear
    const double a = a0 + (a1 - a0) * i / steps;
    profile.emplace_back(ri * std::cos(a), ri * std::sin(a));
    smooth.push_back(i > 0 && i < steps);
  }
  p.meshes.push_back(extrude_xz(cm(profile), -3.0 * kCm, 3.0 * kCm, smooth));
  // One site, inside the silhouette. The cover rests on its cutting edge and the rear end of its arch (the demo
  // scene), so sites there lie on the outline where it meets the table, and the NCC window of an outline site
  // compares the table with the rendered tile's black background (the former cutting_edge and rear_corner sites:
  // -0.94 and -0.98 at the true pose). The smooth arch has no other spot whose shading does not depend on the
  // light (a site on it at 140 degrees scored -0.73: the verifier's headlight against the scene's lamp).
  p.sites = {{Eigen::Vector3d(0, 0, ro * kCm), {0, 0, 1}, "arch_top"}};
  return p;
}

// Label texture, 320 x 256 (the 10 x 8 cm top face at 32 px/cm): white label on a cardboard border, a red corner
// mark, a bold "HVS", lines of text-like bars, a barcode and an arrow to +x. Nothing in it is symmetric, so a
// 180 degree turn (or a mirror) is visible.
std::vector<uint8_t> make_label_png() {
  const cv::Scalar kraft(100, 150, 190), white(240, 245, 245), black(20, 20, 20), red(40, 30, 200);  // BGR
  cv::Mat img(256, 320, CV_8UC3, kraft);
  cv::rectangle(img, cv::Rect(12, 12, 296, 232), white, cv::FILLED);
  const std::vector<cv::Point> mark = {{12, 12}, {76, 12}, {12, 76}};
  cv::fillConvexPoly(img, mark, red, cv::LINE_8);
  cv::putText(img, "HVS", {84, 70}, cv::FONT_HERSHEY_DUPLEX, 2.0, black, 5, cv::LINE_8);
  uint32_t lcg = 12345;
  auto next = [&](int lo, int hi) {
    lcg = lcg * 1664525u + 1013904223u;
    return lo + static_cast<int>((lcg >> 8) % static_cast<uint32_t>(hi - lo + 1));
  };
  for (int line = 0; line < 5; ++line) {  // left-aligned lines of "words", shorter towards the bottom
    int x = 28;
    const int y = 96 + 22 * line, end = 204 - 22 * line;
    while (x < end) {
      const int w = next(10, 34);
      cv::rectangle(img, cv::Rect(x, y, std::min(w, end - x), 10), black, cv::FILLED);
      x += w + next(6, 10);
    }
  }
  for (int x = 180; x < 296;) {  // barcode, bottom right
    const int w = next(1, 4);
    cv::rectangle(img, cv::Rect(x, 206, w, 30), black, cv::FILLED);
    x += w + next(2, 4);
  }
  const std::vector<cv::Point> arrow = {{252, 60}, {300, 96}, {252, 132}, {252, 110}, {216, 110}, {216, 82}, {252, 82}};
  cv::fillPoly(img, std::vector<std::vector<cv::Point>>{arrow}, black, cv::LINE_8);
  std::vector<uint8_t> png;
  cv::imencode(".png", img, png, {cv::IMWRITE_PNG_COMPRESSION, 9});
  return png;
}

// Box: 10 x 8 x 4 cm cardboard box; the label texture covers the top (+z) face, image row 0 at +y.
Part make_box() {
  Part p{"label_box.glb", {}, {{190, 150, 100}, {255, 255, 255}}, {false, true}, make_label_png(), {}};
  const Eigen::Vector3d h(5 * kCm, 4 * kCm, 2 * kCm);
  const std::array<Mesh, 6> faces = box_faces(h);
  Mesh sides;
  for (size_t f = 0; f < 6; ++f)
    if (f != 4) sides.append(faces[f]);
  p.meshes = {sides, faces[4]};
  // Texture pixel (px, py) of the 320 x 256 label lies at x = (px / 320 - 0.5) 10 cm, y = (0.5 - py / 256) 8 cm.
  auto on_label = [&](double px, double py) {
    return Eigen::Vector3d((px / 320 - 0.5) * 2 * h.x(), (0.5 - py / 256) * 2 * h.y(), h.z());
  };
  p.sites = {{on_label(160, 128), {0, 0, 1}, "label_center"},
             {on_label(40, 40), {0, 0, 1}, "label_red_mark"},
             {on_label(265, 96), {0, 0, 1}, "label_arrow"},
             {on_label(238, 221), {0, 0, 1}, "label_barcode"},
             {Eigen::Vector3d(h.x(), h.y(), h.z()), {1, 1, 1}, "corner_xy"},
             {Eigen::Vector3d(-h.x(), -h.y(), h.z()), {-1, -1, 1}, "corner_-x-y"}};
  return p;
}

}  // namespace
}  // namespace hvs::tools

int main(int argc, char** argv) {
  using namespace hvs::tools;
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  for (Part part : {make_base(), make_roller(), make_cover(), make_box()}) {
    const Eigen::Vector3d size = center(part);
    size_t tris = 0;
    for (const Mesh& m : part.meshes) tris += m.indices.size() / 3;
    if (hvs::Status s = write_glb(dir + "/" + part.file, to_glb(part)); !s) {
      std::fprintf(stderr, "%s\n", s.message().c_str());
      return 1;
    }
    std::printf("%-28s %5.1f x %4.1f x %4.1f cm  %5zu triangles  %zu sites\n", part.file.c_str(), size.x() * 100,
                size.y() * 100, size.z() * 100, tris, part.sites.size());
  }
  return 0;
}
