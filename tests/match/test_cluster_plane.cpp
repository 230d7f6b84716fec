// Euclidean clustering (counts, size limits, cross-checked with PCL's EuclideanClusterExtraction on a real
// cloud) and the RANSAC support plane with the points above it.
#include <gtest/gtest.h>

#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>

#include <random>

#include "core/model_io.hpp"
#include "match/cluster.hpp"
#include "match/plane.hpp"

using namespace hvs;
using namespace hvs::match;

namespace {

// A dense block of nx x ny x nz points 5 mm apart starting at o.
void block(std::vector<Eigen::Vector3f>& pts, const Eigen::Vector3f& o, int nx, int ny, int nz) {
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k) pts.push_back(o + 0.005f * Eigen::Vector3f(i, j, k));
}

}  // namespace

TEST(Cluster, DefaultsAreValid) { EXPECT_TRUE(ClusterParams{}.validate().ok()); }

TEST(Cluster, CountsAndSizeLimits) {
  std::vector<Eigen::Vector3f> pts;
  block(pts, {0, 0, 1}, 10, 10, 3);     // 300
  block(pts, {0.2f, 0, 1}, 10, 10, 2);  // 200, 15 cm gap
  block(pts, {0, 0.2f, 1}, 10, 10, 1);  // 100
  for (int k = 0; k < 10; ++k) pts.emplace_back(-0.5f - 0.1f * k, 0, 1);  // isolated noise
  std::shuffle(pts.begin(), pts.end(), std::mt19937(1));
  ClusterParams p;
  p.tolerance_m = 0.01;
  p.min_points = 50;
  auto c = euclidean_clusters(pts, p);
  ASSERT_TRUE(c.ok()) << c.message();
  ASSERT_EQ(c->size(), 3u);
  EXPECT_EQ((*c)[0].size(), 300u);
  EXPECT_EQ((*c)[1].size(), 200u);
  EXPECT_EQ((*c)[2].size(), 100u);
  p.min_points = 150;
  EXPECT_EQ(euclidean_clusters(pts, p)->size(), 2u);
  p.min_points = 50;
  p.max_points = 250;
  auto c2 = euclidean_clusters(pts, p);
  ASSERT_EQ(c2->size(), 2u);
  EXPECT_EQ((*c2)[0].size(), 200u);
  p.tolerance_m = 0.004;  // below the 5 mm spacing: every point alone
  p.min_points = 2;
  p.max_points = 1000;
  EXPECT_EQ(euclidean_clusters(pts, p)->size(), 0u);
  p.tolerance_m = 0.3;  // bridges the gaps between the blocks (and chains the noise points 10 cm apart)
  auto c3 = euclidean_clusters(pts, p);
  ASSERT_EQ(c3->size(), 2u);
  EXPECT_EQ((*c3)[0].size(), 600u);
  EXPECT_EQ((*c3)[1].size(), 10u);
}

TEST(Cluster, SameAsPclOnARealCloud) {
  auto m = load_pcd(std::string(HVS_SHARED_DATA) + "/pcl_test/bun4.pcd");
  ASSERT_TRUE(m.ok()) << m.message();
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& q : m->positions) cloud->push_back({q.x(), q.y(), q.z()});
  for (double tol : {0.004, 0.006, 0.01}) {
    pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
    ec.setClusterTolerance(tol);
    ec.setMinClusterSize(5);
    ec.setMaxClusterSize(100000);
    pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
    ec.setSearchMethod(tree);
    ec.setInputCloud(cloud);
    std::vector<pcl::PointIndices> ref;
    ec.extract(ref);
    ClusterParams p;
    p.tolerance_m = tol;
    p.min_points = 5;
    auto c = euclidean_clusters(m->positions, p);
    ASSERT_TRUE(c.ok());
    ASSERT_EQ(c->size(), ref.size()) << "tolerance " << tol;
    for (size_t i = 0; i < ref.size(); ++i) EXPECT_EQ((*c)[i].size(), ref[i].indices.size()) << "tolerance " << tol;
  }
}

// The voxel-grid union-find gives exactly the components of region growing over the kD-tree: the real bunny
// scan at three tolerances, random clouds with points at all distances round the tolerance, and a cloud with
// coordinates too far out for the grid (the kD-tree path).
TEST(Cluster, GridComponentsEqualRegionGrowing) {
  auto check = [](const std::vector<Eigen::Vector3f>& pts, double tol, const std::string& what) {
    ClusterParams p;
    p.tolerance_m = tol;
    p.min_points = 1;
    auto c = euclidean_clusters(pts, p);
    ASSERT_TRUE(c.ok()) << what;
    auto ref = detail::euclidean_components_reference(pts, static_cast<float>(tol));
    for (auto& r : ref) std::sort(r.begin(), r.end());
    std::stable_sort(ref.begin(), ref.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
    ASSERT_EQ(c->size(), ref.size()) << what;
    for (size_t i = 0; i < ref.size(); ++i) EXPECT_EQ((*c)[i], ref[i]) << what << ", cluster " << i;
  };
  auto m = load_pcd(std::string(HVS_SHARED_DATA) + "/pcl_test/bun4.pcd");
  ASSERT_TRUE(m.ok()) << m.message();
  for (double tol : {0.002, 0.004, 0.01}) check(m->positions, tol, "bun4, tolerance " + std::to_string(tol));
  std::mt19937 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    std::uniform_real_distribution<float> u(-0.05f, 0.05f);
    std::vector<Eigen::Vector3f> pts;
    const int n = 200 + 100 * trial;
    for (int i = 0; i < n; ++i) pts.emplace_back(u(rng), u(rng), 1.0f + u(rng));
    check(pts, 0.003 + 0.0005 * trial, "random cloud " + std::to_string(trial));
  }
  std::vector<Eigen::Vector3f> far;
  block(far, {1e14f, 0, 1}, 4, 4, 1);
  block(far, {-1e14f, 0, 1}, 3, 3, 1);
  check(far, 0.01, "coordinates of 1e14 m");
  ClusterParams p;
  p.tolerance_m = 0.01;
  p.min_points = 1;
  auto c = euclidean_clusters(far, p);
  ASSERT_TRUE(c.ok());
  ASSERT_EQ(c->size(), 2u);
  EXPECT_EQ((*c)[0].size(), 16u);
}

TEST(Plane, RansacFindsTheSupportAndWhatStandsOnIt) {
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0, 0.002f);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  // A table 1 m in front of a camera looking down 30 degrees; two boxes on it; outliers.
  const Eigen::Matrix3f R = Eigen::AngleAxisf(0.5236f, Eigen::Vector3f::UnitX()).toRotationMatrix();
  const Eigen::Vector3f t(0, 0.3f, 1.0f);
  std::vector<Eigen::Vector3f> pts;
  for (int k = 0; k < 3000; ++k) pts.push_back(R * Eigen::Vector3f(u(rng), 0, u(rng)) + t + Eigen::Vector3f::Constant(noise(rng)));
  const size_t n_table = pts.size();
  for (int k = 0; k < 400; ++k) pts.push_back(R * Eigen::Vector3f(0.1f * u(rng), -0.03f - 0.1f * (u(rng) + 0.5f), 0.1f * u(rng)) + t);
  for (int k = 0; k < 200; ++k) pts.emplace_back(u(rng), u(rng), 1 + u(rng));
  auto fit = fit_plane_ransac(pts);
  ASSERT_TRUE(fit.ok()) << fit.message();
  const Eigen::Vector3d up = (R * Eigen::Vector3f(0, -1, 0)).cast<double>();  // towards the camera side
  EXPECT_GT(fit->plane.normal.dot(up), std::cos(1.0 * M_PI / 180));
  EXPECT_NEAR(fit->plane.signed_distance(t.cast<double>()), 0, 0.002);
  EXPECT_GE(fit->inliers.size(), n_table * 99 / 100);
  EXPECT_LT(fit->inlier_rmse, 0.005);
  EXPECT_GT(fit->plane.signed_distance(Eigen::Vector3d::Zero()), 0);  // camera above
  auto above = segment_above_plane(pts, fit->plane, {0.02, 0.2});
  ASSERT_TRUE(above.ok());
  size_t n_box = 0;
  for (int i : *above) n_box += i >= static_cast<int>(n_table) && i < static_cast<int>(n_table + 400);
  EXPECT_EQ(n_box, 400u);
  EXPECT_LT(above->size(), 400u + 60u);  // and a few of the outliers
}

TEST(ClusterPlane, BadInput) {
  std::vector<Eigen::Vector3f> pts(10, Eigen::Vector3f(0, 0, 1));
  pts[4].y() = std::numeric_limits<float>::quiet_NaN();
  auto c = euclidean_clusters(pts);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.message().find("point 4 is not finite"), std::string::npos) << c.message();
  ClusterParams cp;
  cp.tolerance_m = 0;
  EXPECT_NE(cp.validate().message().find("tolerance_m must be finite and > 0"), std::string::npos);
  cp = {};
  cp.max_points = 10;
  EXPECT_NE(cp.validate().message().find("max_points (10) must be >= min_points (50)"), std::string::npos);
  auto pl = fit_plane_ransac(pts);
  ASSERT_FALSE(pl.ok());
  EXPECT_NE(pl.message().find("point 4 is not finite"), std::string::npos) << pl.message();
  auto pl2 = fit_plane_ransac({});
  ASSERT_FALSE(pl2.ok());
  EXPECT_NE(pl2.message().find("at least 3 points"), std::string::npos) << pl2.message();
  PlaneParams pp;
  pp.distance_threshold_m = -1;
  EXPECT_NE(pp.validate().message().find("distance_threshold_m"), std::string::npos);
  auto ab = segment_above_plane(pts, Plane{}, {0.2, 0.1});
  ASSERT_FALSE(ab.ok());
  EXPECT_NE(ab.message().find("min_height_m <= max_height_m"), std::string::npos) << ab.message();
  EXPECT_TRUE(PlaneParams{}.validate().ok());
  EXPECT_TRUE(AboveParams{}.validate().ok());
}
