// finalize_model, point_set_diameter, fit_oriented_box: against brute force and constructed ground truth.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "core/model.hpp"

namespace hvs {
namespace {
using ::testing::HasSubstr;

double brute_diameter(const std::vector<Eigen::Vector3f>& p) {
  double best = 0;
  for (size_t i = 0; i < p.size(); ++i)
    for (size_t j = i + 1; j < p.size(); ++j) best = std::max(best, (p[i] - p[j]).cast<double>().squaredNorm());
  return std::sqrt(best);
}

Eigen::Matrix3d random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

/// Tetrahedron with outward counter-clockwise faces.
Model tetrahedron() {
  Model m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.indices = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
  return m;
}

TEST(CoreDiameter, MatchesBruteForceOnRandomClouds) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 5; ++trial) {
    std::normal_distribution<float> n(0, 1);
    const Eigen::Vector3f scale(0.1f + trial * 0.05f, 0.05f, 0.02f);
    std::vector<Eigen::Vector3f> p(1500);
    for (auto& x : p) x = Eigen::Vector3f(n(rng), n(rng), n(rng)).cwiseProduct(scale);
    const Eigen::Matrix3f R = random_rotation(rng).cast<float>();
    for (auto& x : p) x = R * x;
    const double exact = brute_diameter(p);
    const double fast = point_set_diameter(p);
    EXPECT_LE(fast, exact + 1e-9);
    EXPECT_NEAR(fast, exact, 1e-4 * exact) << "trial " << trial;
  }
}

TEST(CoreDiameter, SmallAndDegenerateSets) {
  EXPECT_EQ(point_set_diameter({}), 0);
  EXPECT_EQ(point_set_diameter({{1, 2, 3}}), 0);
  EXPECT_NEAR(point_set_diameter({{0, 0, 0}, {0.3f, 0.4f, 0}}), 0.5, 1e-7);
  std::vector<Eigen::Vector3f> cube;
  for (int i = 0; i < 8; ++i) cube.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  EXPECT_NEAR(point_set_diameter(cube), std::sqrt(3.0), 1e-6);
}

TEST(CoreOrientedBox, RecoversARotatedBox) {
  std::mt19937 rng(11);
  const Eigen::Vector3d half(0.3, 0.2, 0.1), center(0.05, -0.02, 0.4);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::Matrix3d R = random_rotation(rng);
    std::vector<Eigen::Vector3f> p;
    for (int i = 0; i < 8; ++i) {  // the corners, plus points on the faces
      const Eigen::Vector3d s((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
      p.push_back((center + R * s.cwiseProduct(half)).cast<float>());
    }
    // A symmetric grid on every face, so the principal axes are exactly the box axes.
    for (int axis = 0; axis < 3; ++axis)
      for (int sign : {-1, 1})
        for (int i = 0; i <= 20; ++i)
          for (int j = 0; j <= 20; ++j) {
            Eigen::Vector3d s;
            s[axis] = sign;
            s[(axis + 1) % 3] = -1 + 0.1 * i;
            s[(axis + 2) % 3] = -1 + 0.1 * j;
            p.push_back((center + R * s.cwiseProduct(half)).cast<float>());
          }
    const OrientedBox box = fit_oriented_box(p);
    Eigen::Vector3d got = box.half_extents;
    std::sort(got.data(), got.data() + 3);
    EXPECT_NEAR(got[0], 0.1, 1e-5);
    EXPECT_NEAR(got[1], 0.2, 1e-5);
    EXPECT_NEAR(got[2], 0.3, 1e-5);
    EXPECT_NEAR((box.center - center).norm(), 0, 1e-5);
    EXPECT_NEAR(box.axes.determinant(), 1.0, 1e-9);
    EXPECT_TRUE((box.axes.transpose() * box.axes).isIdentity(1e-9));
    for (const auto& x : p) {
      const Eigen::Vector3d local = box.axes.transpose() * (x.cast<double>() - box.center);
      EXPECT_TRUE((local.cwiseAbs().array() <= box.half_extents.array() + 1e-5).all());
    }
  }
}

TEST(CoreOrientedBox, KeepsTheAxisAlignedBoxWhenItIsSmaller) {
  // Corners of an axis-aligned box plus a dense diagonal streak inside: the principal axes tilt towards
  // the streak, so the axis-aligned box is the tighter one.
  std::vector<Eigen::Vector3f> p;
  for (int i = 0; i < 8; ++i) p.emplace_back((i & 1) ? 1.f : -1.f, (i & 2) ? 0.5f : -0.5f, (i & 4) ? 0.1f : -0.1f);
  for (int i = 0; i <= 200; ++i) {
    const float s = -0.9f + 1.8f * static_cast<float>(i) / 200.f;
    p.emplace_back(s, 0.5f * s, 0.f);
  }
  const OrientedBox box = fit_oriented_box(p);
  EXPECT_TRUE(box.axes.isIdentity(1e-12));
  EXPECT_TRUE(box.half_extents.isApprox(Eigen::Vector3d(1, 0.5, 0.1), 1e-6));
  const auto corners = box.corners();
  ASSERT_EQ(corners.size(), 8u);
  for (const auto& c : corners) EXPECT_TRUE(c.cwiseAbs().isApprox(Eigen::Vector3d(1, 0.5, 0.1), 1e-6));
  EXPECT_EQ(fit_oriented_box({}).half_extents, Eigen::Vector3d::Zero());
}

TEST(CoreFinalize, ComputesOutwardAreaWeightedNormalsBoxAndDiameter) {
  Model m = tetrahedron();
  ASSERT_TRUE(finalize_model(m, "tet").ok());
  ASSERT_EQ(m.normals.size(), 4u);
  const Eigen::Vector3f c(0.25f, 0.25f, 0.25f);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_NEAR(m.normals[i].norm(), 1.0f, 1e-6f);
    EXPECT_GT(m.normals[i].dot(m.positions[i] - c), 0) << "vertex " << i << " normal points inwards";
  }
  // Vertex 0 touches three faces of area 1/2 with normals -x, -y, -z.
  EXPECT_TRUE(m.normals[0].isApprox(-Eigen::Vector3f::Ones().normalized(), 1e-6f));
  EXPECT_NEAR(m.diameter, std::sqrt(2.0), 1e-6);
  EXPECT_GT(m.obb.half_extents.prod(), 0);
}

TEST(CoreFinalize, NormalisesGivenNormalsAndRepairsZeroOnes) {
  Model m = tetrahedron();
  m.normals = {{0, 0, -3}, {0, 0, 0}, {0, 2, 0}, {0, 0, 5}};
  ASSERT_TRUE(finalize_model(m, "tet").ok());
  EXPECT_TRUE(m.normals[0].isApprox(Eigen::Vector3f(0, 0, -1)));
  EXPECT_NEAR(m.normals[1].norm(), 1.0f, 1e-6f);  // recomputed from the faces
  EXPECT_GT(m.normals[1].x(), 0);
}

double signed_volume(const Model& m) {
  double v6 = 0;
  for (size_t f = 0; f + 2 < m.indices.size(); f += 3)
    v6 += m.positions[m.indices[f]].cast<double>().dot(
        m.positions[m.indices[f + 1]].cast<double>().cross(m.positions[m.indices[f + 2]].cast<double>()));
  return v6 / 6;
}

/// Unit cube with 24 vertices (4 per face, as flat shading and texture seams store it), outward faces.
Model seam_cube() {
  Model m;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const uint32_t base = static_cast<uint32_t>(m.positions.size());
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      for (int k = 0; k < 4; ++k) {
        Eigen::Vector3f p = Eigen::Vector3f::Zero();
        p[axis] = static_cast<float>(side);
        p[u] = static_cast<float>(k == 1 || k == 2);
        p[v] = static_cast<float>(k >= 2);
        m.positions.push_back(p);
      }
      // (u, v, axis) is right-handed: counter-clockwise in (u, v) faces +axis.
      const std::vector<uint32_t> out_plus = {base, base + 1, base + 2, base, base + 2, base + 3};
      const std::vector<uint32_t> out_minus = {base, base + 2, base + 1, base, base + 3, base + 2};
      for (uint32_t i : side ? out_plus : out_minus) m.indices.push_back(i);
    }
  return m;
}

void reverse_winding(Model& m) {
  for (size_t f = 0; f + 2 < m.indices.size(); f += 3) std::swap(m.indices[f + 1], m.indices[f + 2]);
}

TEST(CoreOrient, AnInsideOutClosedMeshIsTurnedOutwardWithANote) {
  for (bool seams : {false, true}) {
    SCOPED_TRACE(seams ? "cube with seam vertices" : "tetrahedron");
    Model m = seams ? seam_cube() : tetrahedron();
    const Eigen::Vector3f c = seams ? Eigen::Vector3f::Constant(0.5f) : Eigen::Vector3f::Constant(0.25f);
    ASSERT_GT(signed_volume(m), 0);
    reverse_winding(m);
    // The file's normals agree with its (inside-out) faces: both point in, as in hv_synthetic_dev's obj 5 and 8.
    for (const auto& p : m.positions) m.normals.push_back((c - p).normalized());
    ASSERT_TRUE(finalize_model(m, "inside_out").ok());
    EXPECT_GT(signed_volume(m), 0);
    for (size_t i = 0; i < m.positions.size(); ++i)
      EXPECT_GT(m.normals[i].dot(m.positions[i] - c), 0) << "vertex " << i;
    ASSERT_EQ(m.notes.size(), 1u);
    EXPECT_THAT(m.notes[0], HasSubstr("inside out"));
  }
}

TEST(CoreOrient, OutwardAndOpenMeshesAreLeftAsTheyAre) {
  Model good = seam_cube();
  const std::vector<uint32_t> indices = good.indices;
  ASSERT_TRUE(finalize_model(good, "cube").ok());
  EXPECT_EQ(good.indices, indices);
  EXPECT_TRUE(good.notes.empty());
  // A box with its top face removed, wound inside out: a surface patch (4 of 30 edges on its border), outward
  // is not defined, nothing changes.
  Model open = seam_cube();
  open.indices.resize(open.indices.size() - 6);
  reverse_winding(open);
  const std::vector<uint32_t> open_indices = open.indices;
  ASSERT_TRUE(finalize_model(open, "open").ok());
  EXPECT_EQ(open.indices, open_indices);
  EXPECT_TRUE(open.notes.empty());
  // A closed mesh wound inconsistently (one face turned): left alone as well.
  Model mixed = tetrahedron();
  std::swap(mixed.indices[1], mixed.indices[2]);
  ASSERT_TRUE(finalize_model(mixed, "mixed").ok());
  EXPECT_TRUE(mixed.notes.empty());
}

/// A latitude-longitude sphere of radius 1 about c (outward), `rings` x `segments` quads between two poles.
Model sphere(const Eigen::Vector3f& c, int rings, int segments) {
  Model m;
  m.positions.push_back(c + Eigen::Vector3f::UnitZ());
  for (int r = 1; r < rings; ++r)
    for (int k = 0; k < segments; ++k) {
      const float th = static_cast<float>(M_PI * r / rings), ph = static_cast<float>(2 * M_PI * k / segments);
      m.positions.push_back(c + Eigen::Vector3f(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)));
    }
  m.positions.push_back(c - Eigen::Vector3f::UnitZ());
  const uint32_t south = static_cast<uint32_t>(m.positions.size() - 1);
  auto at = [&](int r, int k) { return static_cast<uint32_t>(1 + (r - 1) * segments + (k % segments)); };
  for (int k = 0; k < segments; ++k) {
    m.indices.insert(m.indices.end(), {0u, at(1, k), at(1, k + 1)});
    m.indices.insert(m.indices.end(), {south, at(rings - 1, k + 1), at(rings - 1, k)});
    for (int r = 1; r + 1 < rings; ++r)
      m.indices.insert(m.indices.end(), {at(r, k), at(r + 1, k), at(r + 1, k + 1), at(r, k), at(r + 1, k + 1), at(r, k + 1)});
  }
  return m;
}

TEST(CoreOrient, AnInsideOutMeshWithSmallHolesIsTurnedOutward) {
  // Like a scan with an open bottom (the Stanford bunny has 144 border edges among 24,000): the holes are closed
  // by cones to the centroid, off the origin so that the signed volume must be taken about it.
  const Eigen::Vector3f c(3, -2, 5);
  Model m = sphere(c, 16, 24);
  ASSERT_GT(signed_volume(m), 0);
  m.indices.erase(m.indices.begin() + 3 * 40, m.indices.begin() + 3 * 43);  // three triangles: holes
  reverse_winding(m);
  ASSERT_TRUE(finalize_model(m, "sphere").ok());
  for (size_t i = 0; i < m.positions.size(); ++i)
    if (m.normals[i].squaredNorm() > 0) EXPECT_GT(m.normals[i].dot(m.positions[i] - c), 0) << "vertex " << i;
  ASSERT_EQ(m.notes.size(), 1u);
  EXPECT_THAT(m.notes[0], HasSubstr("border edges closed"));
  // A flat sheet has no inside: a 6 x 6 grid of squares wound either way is left alone.
  for (bool reversed : {false, true}) {
    Model sheet;
    for (int y = 0; y <= 6; ++y)
      for (int x = 0; x <= 6; ++x) sheet.positions.emplace_back(x, y, 0);
    for (uint32_t y = 0; y < 6; ++y)
      for (uint32_t x = 0; x < 6; ++x) {
        const uint32_t a = y * 7 + x;
        sheet.indices.insert(sheet.indices.end(), {a, a + 1, a + 8, a, a + 8, a + 7});
      }
    if (reversed) reverse_winding(sheet);
    const auto before = sheet.indices;
    ASSERT_TRUE(finalize_model(sheet, "sheet").ok());
    EXPECT_EQ(sheet.indices, before);
    EXPECT_TRUE(sheet.notes.empty());
  }
}

TEST(CoreOrient, GivenNormalsPointingIntoAClosedMeshAreTurnedRound) {
  Model m = tetrahedron();
  const Eigen::Vector3f c(0.25f, 0.25f, 0.25f);
  for (const auto& p : m.positions) m.normals.push_back((p - c).normalized());
  m.normals[1] = -m.normals[1], m.normals[3] = -m.normals[3];
  ASSERT_TRUE(finalize_model(m, "tet").ok());
  for (size_t i = 0; i < 4; ++i) EXPECT_GT(m.normals[i].dot(m.positions[i] - c), 0) << "vertex " << i;
  ASSERT_EQ(m.notes.size(), 1u);
  EXPECT_THAT(m.notes[0], HasSubstr("2 of 4 vertex normals pointed against their triangles"));
}

TEST(CoreFinalize, RejectsBrokenModelsWithClearMessages) {
  Model m = tetrahedron();
  m.indices[4] = 7;
  EXPECT_EQ(finalize_model(m, "tet.ply").message(),
            "tet.ply: triangle 1 references vertex 7 but only 4 vertices exist");
  m = tetrahedron();
  m.positions[2].y() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THAT(finalize_model(m, "tet.ply").message(), HasSubstr("vertex 2 has a non-finite position"));
  m = tetrahedron();
  m.normals.resize(3);
  EXPECT_THAT(finalize_model(m, "tet.ply").message(), HasSubstr("3 normals for 4 vertices"));
  m = tetrahedron();
  m.indices.pop_back();
  EXPECT_THAT(finalize_model(m, "tet.ply").message(), HasSubstr("not a multiple of 3"));
  m = tetrahedron();
  m.indices.clear();
  EXPECT_THAT(finalize_model(m, "tet.ply").message(), HasSubstr("mesh has no triangles"));
  m = tetrahedron();
  m.uvs.assign(4, Eigen::Vector2f::Zero());
  EXPECT_THAT(finalize_model(m, "tet.ply").message(), HasSubstr("texture coordinates but no texture"));
  Model empty;
  EXPECT_EQ(finalize_model(empty, "x").message(), "x: model has no vertices");
  m = tetrahedron();
  m.kind = ModelKind::PointSet;
  EXPECT_THAT(finalize_model(m, "x").message(), HasSubstr("point set has triangle indices"));
}

TEST(CoreFinalize, PointSetsGetRadiiFromTheSpacingAndNormals) {
  // A 1 cm grid on a plane: the mean nearest-neighbour spacing is 1 cm, radius 0.7 cm.
  Model m;
  m.kind = ModelKind::PointSet;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 40; ++j) m.positions.emplace_back(0.01f * i, 0.01f * j, 0.5f);
  ASSERT_TRUE(finalize_model(m, "grid").ok());
  ASSERT_EQ(m.radii.size(), m.positions.size());
  EXPECT_NEAR(m.radii[0], 0.007f, 1e-4f);
  ASSERT_EQ(m.normals.size(), m.positions.size());
  for (const auto& n : m.normals) EXPECT_NEAR(std::abs(n.z()), 1.0f, 1e-4f);
  // Given radii are kept.
  Model k;
  k.kind = ModelKind::PointSet;
  k.positions = {{0, 0, 0}, {1, 0, 0}};
  k.radii = {0.5f, 0.5f};
  ASSERT_TRUE(finalize_model(k, "two").ok());
  EXPECT_EQ(k.radii[1], 0.5f);
  k.radii[0] = 0;
  EXPECT_THAT(finalize_model(k, "two").message(), HasSubstr("point 0 has a radius"));
}

}  // namespace
}  // namespace hvs
