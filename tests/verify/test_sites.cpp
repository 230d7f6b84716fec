// Correlation sites on the label box (assets/label_box.glb: a flat box with a printed label on its top face and
// sites in its glTF extras), seen from above in a synthetic frame rendered by the CPU reference: the label the
// right way round correlates, turned by 180 degrees about the optical axis (same silhouette and depth) it does not.
// And automatic site selection (select_sites) on the label box and on the real LM-O can.
#include "verify/sites.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>

#include "core/bop.hpp"
#include "core/model_io.hpp"
#include "render/cpu_renderer.hpp"
#include "verify/verifier.hpp"

namespace hvs {
namespace {

constexpr int kBoxId = 1, kTableId = 2;
const Camera kCam{600, 600, 319.5, 239.5, 640, 480};

Model load_label_box() {
  auto m = load_gltf(std::string(HVS_SOURCE_DIR) + "/assets/label_box.glb", {.id = kBoxId});
  if (!m) ADD_FAILURE() << m.message();
  return m ? *m : Model{};
}

/// A grey table top: a 1.2 m square in the model's z = 0 plane, facing -z (the camera at the origin).
Model make_table() {
  Model m;
  m.id = kTableId;
  const float h = 0.6f;
  m.positions = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}};
  m.normals.assign(4, Eigen::Vector3f(0, 0, -1));
  m.colors.assign(4, Rgba8{90, 96, 88, 255});
  m.indices = {0, 1, 2, 0, 2, 3};
  EXPECT_TRUE(finalize_model(m, "table").ok());
  return m;
}

/// The box seen from above, 40 cm below the camera (model +z towards the camera), turned 20 degrees in the image.
Pose box_from_above() {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(20 * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                            Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return {R, {0.01, -0.005, 0.40}};
}

/// `T` turned by `deg` about the camera's optical-axis direction through the model centre.
Pose turn_about_view_axis(const Pose& T, const Eigen::Vector3d& centre_model, double deg) {
  const Eigen::Vector3d c = T * centre_model;
  const Eigen::Matrix3d Rd = Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return {Rd * T.R, Rd * (T.t - c) + c};
}

/// The observed frame: the box at `T_box` on the table, rendered (depth + colour) by the CPU reference.
Frame synthetic_frame(const RenderModelLibrary& lib, const Pose& T_box) {
  const Pose table{Eigen::Matrix3d::Identity(), {0, 0, T_box.t.z() + 0.02}};  // under the box's bottom face
  auto full = CpuRenderer(lib).render_full(kCam, {Hypothesis{kBoxId, T_box, 1}, Hypothesis{kTableId, table, 1}});
  EXPECT_TRUE(full.ok());
  Frame f;
  f.camera = kCam;
  f.depth = full->depth;
  f.color = ColorImage(kCam.width, kCam.height);
  for (size_t i = 0; i < f.color.data.size(); ++i)
    f.color.data[i] = {full->color.data[i].r, full->color.data[i].g, full->color.data[i].b};
  return f;
}

struct LabelBoxScene {
  Model box = load_label_box();
  RenderModelLibrary lib;
  Pose truth = box_from_above();
  Pose turned = turn_about_view_axis(truth, box.obb.center, 180);
  Frame frame;

  explicit LabelBoxScene(const std::vector<CorrelationSite>* sites = nullptr) {
    if (sites) box.sites = *sites;
    EXPECT_TRUE(lib.add(box).ok());
    EXPECT_TRUE(lib.add(make_table()).ok());
    frame = synthetic_frame(lib, truth);
  }
  std::vector<HypothesisResult> verify() {
    auto backend = make_cpu_backend(lib, RenderParams{}, VerifyParams{}.evidence);
    auto r = verify_hypotheses(*backend, frame, {Hypothesis{kBoxId, truth, 1}, Hypothesis{kBoxId, turned, 1}},
                               VerifyParams{});
    EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.message());
    std::vector<HypothesisResult> by_index(2);
    if (r)
      for (auto& h : *r) by_index.at(h.index) = h;
    return by_index;
  }
};

void print(const char* what, const HypothesisResult& r) {
  std::printf("%-22s %-22s inliers %.3f conflicts %.3f hue %.3f score %.3f sites %d min ncc %.3f:", what,
              reason_name(r.verdict.reason), r.verdict.inlier_fraction, r.verdict.conflict_fraction,
              r.verdict.hue_consistency, r.verdict.score, r.verdict.sites_visible, r.verdict.min_site_ncc);
  for (const SiteEvidence& s : r.evidence.sites)
    if (s.visible()) std::printf(" %.2f", s.ncc);
    else std::printf(" (%d)", static_cast<int>(s.visibility));
  std::printf("\n");
}

TEST(LabelBox, TruePoseCorrelatesAndTheUpsideDownLabelDoesNot) {
  LabelBoxScene scene;
  ASSERT_EQ(scene.box.sites.size(), 6u);
  const auto r = scene.verify();
  print("label box, true", r[0]);
  print("label box, turned 180", r[1]);

  EXPECT_TRUE(r[0].verdict.accepted) << r[0].verdict.detail;
  // label_arrow sits inside the filled arrow head: at 40 cm its 15-px window (1 cm) is all black, so Flat.
  ASSERT_EQ(r[0].evidence.sites.size(), 6u);
  EXPECT_EQ(scene.box.sites[2].name, "label_arrow");
  EXPECT_EQ(r[0].evidence.sites[2].visibility, SiteVisibility::Flat);
  EXPECT_EQ(r[0].verdict.sites_visible, 5);
  EXPECT_GT(r[0].verdict.min_site_ncc, 0.9);
  EXPECT_GT(r[0].verdict.inlier_fraction, 0.99);

  // Same silhouette and depth: the depth alone accepts the turned box ...
  EXPECT_GT(r[1].verdict.inlier_fraction, 0.97);
  HypothesisEvidence depth_only = r[1].evidence;
  depth_only.sites.clear();
  EXPECT_TRUE(judge(depth_only, VerifyParams{}).accepted);
  // ... the label's correlation sites reject it.
  EXPECT_FALSE(r[1].verdict.accepted);
  EXPECT_EQ(r[1].verdict.reason, RejectReason::SiteBelowThreshold) << r[1].verdict.detail;
  EXPECT_LT(r[1].verdict.min_site_ncc, VerifyParams{}.min_site_ncc);
}

/// Distance from p to triangle abc (Ericson, Real-Time Collision Detection, 5.1.5).
double point_triangle_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                               const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return (p - a).norm();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return (p - b).norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return (p - c).norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  const double denom = 1.0 / (va + vb + vc);
  return (p - (a + ab * vb * denom + ac * vc * denom)).norm();
}

/// Distance to the nearest triangle (only triangles whose face normal is within 8 degrees of `normal`, if given).
double distance_to_mesh(const Model& m, const Eigen::Vector3f& p, const Eigen::Vector3f* normal = nullptr) {
  double best = 1e30;
  for (size_t f = 0; f + 2 < m.indices.size(); f += 3) {
    const Eigen::Vector3d a = m.positions[m.indices[f]].cast<double>(), b = m.positions[m.indices[f + 1]].cast<double>(),
                          c = m.positions[m.indices[f + 2]].cast<double>();
    if (normal && (b - a).cross(c - a).normalized().dot(normal->cast<double>()) < std::cos(8 * M_PI / 180)) continue;
    best = std::min(best, point_triangle_distance(p.cast<double>(), a, b, c));
  }
  return best;
}

double distance_to_nearest_vertex(const Model& m, const Eigen::Vector3f& p) {
  double best = 1e30;
  for (const Eigen::Vector3f& q : m.positions) best = std::min(best, static_cast<double>((q - p).norm()));
  return best;
}

/// The checks every selection must pass: enough sites, on the surface, unit normals, spread out, deterministic.
void expect_good_sites(const Model& m, const std::vector<CorrelationSite>& sites, const SiteSelectionParams& params) {
  EXPECT_GE(sites.size(), 3u);
  EXPECT_LE(sites.size(), static_cast<size_t>(params.max_sites));
  for (size_t i = 0; i < sites.size(); ++i) {
    SCOPED_TRACE(sites[i].name);
    EXPECT_LT(distance_to_mesh(m, sites[i].position), 1e-3) << "site is not on the surface";
    EXPECT_NEAR(sites[i].normal.norm(), 1.0f, 1e-4);
    for (size_t j = 0; j < i; ++j)
      EXPECT_GE((sites[i].position - sites[j].position).norm(), params.min_separation * m.diameter - 1e-6);
  }
  const std::vector<CorrelationSite> again = select_sites(m, params);
  ASSERT_EQ(again.size(), sites.size());
  for (size_t i = 0; i < sites.size(); ++i) {
    EXPECT_EQ(again[i].position, sites[i].position);
    EXPECT_EQ(again[i].normal, sites[i].normal);
    EXPECT_EQ(again[i].name, sites[i].name);
  }
}

TEST(SelectSites, LabelBoxWithoutItsSitesFindsTheLabel) {
  Model box = load_label_box();
  box.sites.clear();
  const SiteSelectionParams params;
  const std::vector<CorrelationSite> sites = select_sites(box, params);
  std::printf("label box: %zu sites\n", sites.size());
  for (const CorrelationSite& s : sites)
    std::printf("  %s (%.4f, %.4f, %.4f) n (%.2f, %.2f, %.2f)\n", s.name.c_str(), s.position.x(), s.position.y(),
                s.position.z(), s.normal.x(), s.normal.y(), s.normal.z());
  expect_good_sites(box, sites, params);
  // Most sites are on the label (top face, texture corners); the others on box corners (shading). Each normal
  // is that of the face the site lies on.
  int on_label = 0;
  for (const CorrelationSite& s : sites) {
    on_label += std::abs(s.position.z() - 0.02f) < 1e-3f && s.normal.z() > 0.99f;
    EXPECT_LT(distance_to_mesh(box, s.position, &s.normal), 1e-3) << s.name << ": normal is not its face's";
  }
  EXPECT_GE(on_label, 4);
  // The automatic sites do the job of the hand-placed ones.
  LabelBoxScene scene(&sites);
  const auto r = scene.verify();
  print("auto sites, true", r[0]);
  print("auto sites, turned 180", r[1]);
  EXPECT_TRUE(r[0].verdict.accepted) << r[0].verdict.detail;
  EXPECT_EQ(r[1].verdict.reason, RejectReason::SiteBelowThreshold) << r[1].verdict.detail;
}

TEST(SelectSites, LmoCan) {
  auto ds = open_bop_dataset(std::string(HVS_SHARED_DATA) + "/bop_lmo_sample");
  ASSERT_TRUE(ds.ok()) << ds.message();
  auto can = load_bop_model(*ds, 5);
  ASSERT_TRUE(can.ok()) << can.message();
  const SiteSelectionParams params;
  const std::vector<CorrelationSite> sites = select_sites(*can, params);
  std::printf("LM-O can: %zu sites\n", sites.size());
  expect_good_sites(*can, sites, params);
  for (const CorrelationSite& s : sites) EXPECT_LT(distance_to_nearest_vertex(*can, s.position), 3e-3) << s.name;
}

TEST(SelectSites, NothingForModelsWithoutColourOrBadParams) {
  Model box = load_label_box();
  Model plain = box;
  plain.texture = {}, plain.uvs.clear(), plain.colors.clear(), plain.has_base_color = false, plain.sites.clear();
  ASSERT_FALSE(plain.has_photometric());
  EXPECT_TRUE(select_sites(plain).empty());
  SiteSelectionParams bad;
  bad.views = 0;
  EXPECT_TRUE(select_sites(box, bad).empty());
  EXPECT_THAT(bad.validate().message(), ::testing::HasSubstr("views"));
  EXPECT_TRUE(SiteSelectionParams{}.validate().ok());

  std::vector<Model> models = {box, plain};
  models[0].sites.clear();
  auto given = prepare_models_for_verification(models);
  ASSERT_TRUE(given.ok());
  EXPECT_EQ(*given, 1);
  EXPECT_GE(models[0].sites.size(), 3u);
  EXPECT_TRUE(models[1].sites.empty());
  EXPECT_FALSE(prepare_models_for_verification(models, bad).ok());
}

}  // namespace
}  // namespace hvs
