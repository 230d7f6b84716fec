// Physical consistency from the models themselves (core/solid.hpp, verify/collision.hpp interpenetration()):
// the hv_synthetic_dev models (box, cylinder, torus, cone, L-bracket, disc, tape dispenser, bunny) touching at
// 1 mm in several orientations never interpenetrate, pushed 10 mm into each other always do; the YCB-Video ground
// truth pairs (5-6 mm of annotation overlap) do not; the benchmark's interpenetrating duplicates do; a point set
// (the PCL milk carton) is a solid too.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include "core/bop.hpp"
#include "core/kdtree.hpp"
#include "core/solid.hpp"
#include "render/render_model.hpp"
#include "verify/collision.hpp"
#include "verify/scene.hpp"

namespace hvs {
namespace {

const std::string kData = HVS_SHARED_DATA;
constexpr double kTolerance = SceneParams{}.max_interpenetration_m;

/// A model and a dense sample of its surface (1 mm: an independent measure of the gap between two models).
struct Shape {
  Model model;
  std::shared_ptr<SolidModel> solid;
  std::vector<Eigen::Vector3f> dense;
  Eigen::Vector3f lo, hi;  ///< the dense sample's box
};

Shape shape(const std::string& dataset, int obj) {
  Shape s;
  auto ds = open_bop_dataset(dataset);
  EXPECT_TRUE(ds.ok()) << ds.message();
  auto m = load_bop_model(*ds, obj);
  EXPECT_TRUE(m.ok()) << m.message();
  s.model = std::move(*m);
  auto solid = SolidModel::create(s.model);
  EXPECT_TRUE(solid.ok()) << solid.message();
  s.solid = *solid;
  // The dense sample: every triangle's barycentric lattice at 1 mm (vertices and edges included).
  for (size_t t = 0; t + 2 < s.model.indices.size(); t += 3) {
    const Eigen::Vector3f a = s.model.positions[s.model.indices[t]], b = s.model.positions[s.model.indices[t + 1]],
                          c = s.model.positions[s.model.indices[t + 2]];
    const int k = std::max(1, static_cast<int>(std::ceil(std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()}) / 1e-3f)));
    for (int i = 0; i <= k; ++i)
      for (int j = 0; j <= k - i; ++j) s.dense.push_back(a + (b - a) * (float(i) / k) + (c - a) * (float(j) / k));
  }
  s.lo = s.hi = s.dense.front();
  for (const auto& p : s.dense) s.lo = s.lo.cwiseMin(p), s.hi = s.hi.cwiseMax(p);
  return s;
}

/// The closest points of a (at the origin; `tree` over its dense sample) and b posed by Tb, in a's frame.
struct Gap {
  double d = 1e30;
  Eigen::Vector3f on_a, on_b;
};
Gap gap(const KdTree& tree, const Shape& a, const Shape& b, const Pose& Tb) {
  Gap g;
  const Eigen::Vector3f margin = Eigen::Vector3f::Constant(0.005f);
  for (const auto& p : b.dense) {
    const Eigen::Vector3f q = (Tb * p.cast<double>()).cast<float>();
    // Points more than 5 mm outside a's box are farther than the gaps this test looks at.
    if ((q.array() < (a.lo - margin).array()).any() || (q.array() > (a.hi + margin).array()).any()) continue;
    size_t k = 0;
    float d2 = 0;
    if (!tree.nearest(q, k, d2)) continue;
    if (std::sqrt(static_cast<double>(d2)) < g.d) g.d = std::sqrt(static_cast<double>(d2)), g.on_a = a.dense[k], g.on_b = q;
  }
  return g;
}

/// Whether the surface around vertex v is a face: every vertex within 8 mm has its normal within 35 degrees.
bool on_a_face(const Model& m, size_t v) {
  const Eigen::Vector3f n = m.normals[v].normalized();
  for (size_t k = 0; k < m.positions.size(); ++k)
    if ((m.positions[k] - m.positions[v]).norm() < 0.008f && m.normals[k].normalized().dot(n) < std::cos(0.6109f))
      return false;
  return true;
}

// Two models face to face: a vertex on a face of b placed against a vertex on a face of a, their normals
// opposite, b turned about the normal at random, and b moved out along the normal until the surfaces are 1 mm
// apart (the dense samples' gap, bisected). A case counts when those two vertices are where the models touch
// (no other part of them came closer first). Pushed 11 mm back along the normal, the faces are 10 mm into each
// other. Edge and corner contacts are left out on purpose: pushed 10 mm along a line, two box corners overlap by a
// corner cube that a 10/sqrt(3) = 5.8 mm move separates, and that is what interpenetration() answers.
TEST(SolidCollision, TheSyntheticModelsTouchingAt1mmNeverInterpenetrateAndPushed10mmInAlwaysDo) {
  const std::string ds = kData + "/hv_synthetic_dev/dataset";
  std::map<int, Shape> shapes;
  std::map<int, std::unique_ptr<KdTree>> trees;
  for (int id : {1, 2, 3, 4, 5, 6, 7, 8}) {
    shapes.emplace(id, shape(ds, id));
    trees.emplace(id, std::make_unique<KdTree>(shapes.at(id).dense));
  }
  // The L-bracket (5) and the bunny (8) are remeshed surfaces with few flat patches 8 mm wide that touch first
  // where this places them; the benchmark's ground-truth pairs and duplicates below cover them.
  const std::vector<std::pair<int, int>> pairs = {{1, 2}, {3, 4}, {6, 1}, {7, 3}, {4, 4}, {6, 6}, {2, 7}, {1, 3}};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI);
  int cases = 0;
  for (const auto& [ia, ib] : pairs) {
    const Shape& a = shapes.at(ia);
    const Shape& b = shapes.at(ib);
    std::uniform_int_distribution<size_t> va_of(0, a.model.positions.size() - 1), vb_of(0, b.model.positions.size() - 1);
    int found = 0;
    for (int attempt = 0; attempt < 200 && found < 3; ++attempt) {
      const size_t va = va_of(rng), vb = vb_of(rng);
      if (!on_a_face(a.model, va) || !on_a_face(b.model, vb)) continue;
      const Eigen::Vector3d pa = a.model.positions[va].cast<double>(), na = a.model.normals[va].cast<double>().normalized();
      const Eigen::Vector3d pb = b.model.positions[vb].cast<double>(), nb = b.model.normals[vb].cast<double>().normalized();
      Pose Tb;
      Tb.R = (Eigen::AngleAxisd(angle(rng), na) * Eigen::Quaterniond::FromTwoVectors(nb, -na)).toRotationMatrix();
      auto at = [&](double s) {  // b's vertex s out from a's along a's normal
        Pose p = Tb;
        p.t = pa + s * na - Tb.R * pb;
        return p;
      };
      double lo = 0, hi = 0.3;  // bisect the offset for a 1 mm gap
      for (int it = 0; it < 17; ++it) {
        const double mid = 0.5 * (lo + hi);
        (gap(*trees.at(ia), a, b, at(mid)).d > 0.001 ? hi : lo) = mid;
      }
      if (hi > 0.0015) continue;  // another part of them touches first: not this face against that one
      const Pose contact = at(hi);
      const double touching = interpenetration(*a.solid, Pose{}, *b.solid, contact);
      EXPECT_LE(touching, kTolerance) << "obj " << ia << " and " << ib << " 1 mm apart: " << 1e3 * touching << " mm";
      Pose pushed = contact;
      pushed.t -= 0.011 * na;
      const double in = interpenetration(*a.solid, Pose{}, *b.solid, pushed);
      EXPECT_GT(in, kTolerance) << "obj " << ia << " and " << ib << " 10 mm into each other: " << 1e3 * in << " mm";
      std::printf("  obj %d / obj %d: 1 mm apart %.1f mm, 10 mm in %.1f mm\n", ia, ib, 1e3 * touching, 1e3 * in);
      ++found;
    }
    EXPECT_EQ(found, 3) << "obj " << ia << " / obj " << ib << ": too few face-to-face contacts found";
    cases += found;
  }
  EXPECT_EQ(cases, 24);
}

/// Every pair of ground-truth instances in one image of a BOP dataset, and how deep their models interpenetrate.
struct GtPair {
  int scene, im, obj_a, obj_b;
  double depth_m;
};
std::vector<GtPair> ground_truth_pairs(const std::string& root) {
  auto ds = open_bop_dataset(root);
  EXPECT_TRUE(ds.ok()) << ds.message();
  if (!ds.ok()) return {};
  std::map<int, Shape> shapes;
  std::vector<GtPair> out;
  for (int scene : ds->scene_ids()) {
    auto gt = read_scene_gt(ds->scene_dir(scene) + "/scene_gt.json");
    EXPECT_TRUE(gt.ok()) << gt.message();
    if (!gt.ok()) continue;
    for (const auto& [im, inst] : *gt)
      for (size_t i = 0; i < inst.size(); ++i)
        for (size_t j = i + 1; j < inst.size(); ++j) {
          for (int id : {inst[i].obj_id, inst[j].obj_id})
            if (!shapes.count(id)) shapes.emplace(id, shape(root, id));
          out.push_back({scene, im, inst[i].obj_id, inst[j].obj_id,
                         interpenetration(*shapes.at(inst[i].obj_id).solid, inst[i].T_cam_model,
                                          *shapes.at(inst[j].obj_id).solid, inst[j].T_cam_model)});
        }
  }
  return out;
}

TEST(SolidCollision, TheYcbvGroundTruthPairsDoNotInterpenetrate) {
  const std::vector<GtPair> pairs = ground_truth_pairs(kData + "/ycbv_sample");
  for (const GtPair& p : pairs) {
    std::printf("  scene %d image %d: obj %d / obj %d interpenetrate %.1f mm\n", p.scene, p.im, p.obj_a, p.obj_b,
                1e3 * p.depth_m);
    EXPECT_LE(p.depth_m, kTolerance) << "obj " << p.obj_a << " / " << p.obj_b;
  }
  EXPECT_GE(pairs.size(), 6u);
}

// Model preparation builds the grids (RenderModelLibrary::prepare_solids, used by recognize's and the server's model
// loading), so the first frame's verification does not; the grid is the one the first query would have built.
TEST(SolidCollision, ALibraryPreparesEveryModelsGridUpFront) {
  RenderModelLibrary lib;
  std::vector<std::shared_ptr<SolidModel>> lazy;
  for (int obj : {1, 3, 8}) {
    Shape s = shape(kData + "/ycbv_sample", obj);
    ASSERT_TRUE(lib.add(s.model).ok());
    lazy.push_back(s.solid);
  }
  for (const auto& [id, m] : lib.all()) {
    ASSERT_TRUE(m->solid) << id;
    EXPECT_FALSE(m->solid->prepared()) << id;
  }
  lib.prepare_solids();
  size_t k = 0;
  for (const auto& [id, m] : lib.all()) {
    EXPECT_TRUE(m->solid->prepared()) << id;
    EXPECT_FALSE(lazy[k]->prepared()) << id;
    const Eigen::Vector3d p = m->solid->surface().front().cast<double>() + Eigen::Vector3d(0.002, -0.001, 0.003);
    EXPECT_EQ(m->solid->distance(p), lazy[k]->distance(p)) << id;  // the query builds the lazy one: the same grid
    EXPECT_TRUE(lazy[k]->prepared()) << id;
    EXPECT_EQ(m->solid->interior().size(), lazy[k]->interior().size()) << id;
    ++k;
  }
}

TEST(SolidCollision, TheBenchmarksGroundTruthPairsDoNotInterpenetrate) {
  // hv_synthetic_dev's scenes: objects resting 0.5-2 mm apart (checked with mesh distance queries, its README).
  const std::vector<GtPair> pairs = ground_truth_pairs(kData + "/hv_synthetic_dev/dataset");
  double worst = 0;
  for (const GtPair& p : pairs) {
    if (p.depth_m > 0) std::printf("  scene %d: obj %d / obj %d %.1f mm\n", p.scene, p.obj_a, p.obj_b, 1e3 * p.depth_m);
    worst = std::max(worst, p.depth_m);
    EXPECT_LE(p.depth_m, kTolerance) << "scene " << p.scene << " obj " << p.obj_a << " / " << p.obj_b;
  }
  std::printf("  %zu pairs, the deepest %.1f mm\n", pairs.size(), 1e3 * worst);
  EXPECT_GE(pairs.size(), 20u);
}

TEST(SolidCollision, TheBenchmarksInterpenetratingDuplicatesAlwaysCollide) {
  // hv_synthetic_dev's dup_correct / dup_wrong pairs: one near the truth, the other moved 0.15-0.3 x diameter
  // sideways into it (its README).
  const std::string root = kData + "/hv_synthetic_dev";
  auto rows = read_bop_results(root + "/hypotheses.csv");
  ASSERT_TRUE(rows.ok());
  std::ifstream labels(root + "/labels.csv");
  std::string line;
  std::getline(labels, line);
  std::map<std::pair<int, int>, std::vector<int>> dup_rows;  // (scene, obj) -> rows
  std::vector<std::string> kinds;
  while (std::getline(labels, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    if (f[6] == "dup_correct" || f[6] == "dup_wrong") dup_rows[{std::stoi(f[0]), std::stoi(f[4])}].push_back(std::stoi(f[2]));
  }
  std::map<int, Shape> shapes;
  int pairs = 0;
  for (const auto& [key, rs] : dup_rows) {
    if (rs.size() != 2) continue;
    const int obj = key.second;
    if (!shapes.count(obj)) shapes.emplace(obj, shape(root + "/dataset", obj));
    const Shape& s = shapes.at(obj);
    const double d = interpenetration(*s.solid, rows->rows[rs[0]].hypothesis.T_cam_model, *s.solid,
                                      rows->rows[rs[1]].hypothesis.T_cam_model);
    std::printf("  scene %d obj %d: the duplicates interpenetrate %.1f mm\n", key.first, obj, 1e3 * d);
    EXPECT_GT(d, kTolerance) << "scene " << key.first << " obj " << obj;
    ++pairs;
  }
  EXPECT_GE(pairs, 5);
}

TEST(SolidCollision, ThicknessIsTheLargestBallInside) {
  // The disc is 12 mm thick, the L-bracket's plates 16 mm (its models_info.json and mesh): the tolerance for
  // thin models (SceneParams::thin_part_fraction) is taken from these.
  const std::string ds = kData + "/hv_synthetic_dev/dataset";
  EXPECT_NEAR(shape(ds, 6).solid->thickness(), 0.012, 0.002);
  // Where the L-bracket's two plates meet, a ball fits that is wider than either plate: up to 16 (1 + (sqrt 2 - 1))
  // = 22.6 mm at the inner corner's bisector, less as the outer corner is square.
  EXPECT_GE(shape(ds, 5).solid->thickness(), 0.015);
  EXPECT_LE(shape(ds, 5).solid->thickness(), 0.0226);
  EXPECT_GT(shape(ds, 1).solid->thickness(), 0.035);  // the 50 mm box: thicker than the grid's clamp band shows
}

TEST(SolidCollision, APointSetIsASolidToo) {
  Shape milk;
  auto ds = open_bop_dataset(kData + "/pcl_milk_bop");
  ASSERT_TRUE(ds.ok());
  auto m = load_bop_model(*ds, 1);
  ASSERT_TRUE(m.ok());
  ASSERT_EQ(m->kind, ModelKind::PointSet);
  auto solid = SolidModel::create(*m);
  ASSERT_TRUE(solid.ok()) << solid.message();
  EXPECT_FALSE((*solid)->interior().empty());
  const Eigen::Vector3d c = m->obb.center;
  EXPECT_LT((*solid)->distance(c), 0) << "the centre of the carton is inside it";
  Pose shifted;
  shifted.t = m->obb.axes.col(0) * m->obb.half_extents.x();  // half its width sideways: a duplicate
  EXPECT_GT(interpenetration(**solid, Pose{}, **solid, shifted), kTolerance);
  Pose apart;  // side by side, 2 mm apart (the solid of a point set is closed by its oriented box)
  apart.t = m->obb.axes.col(0) * (2 * m->obb.half_extents.x() + 0.002);
  EXPECT_LE(interpenetration(**solid, Pose{}, **solid, apart), kTolerance);
}

}  // namespace
}  // namespace hvs
