// Resting orientations, start poses on a support plane and multi-start ICP on a synthetic box scene.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "match/candidates.hpp"
#include "tests/support/test_models.hpp"

using namespace hvs;
using namespace hvs::match;

TEST(Candidates, DefaultsAreValid) {
  EXPECT_TRUE(CandidateParams{}.validate().ok());
  EXPECT_TRUE(CandidateModelParams{}.validate().ok());
  EXPECT_TRUE(RestingParams{}.validate().ok());
}

TEST(Candidates, BoxRestsOnItsSixFacesLargestFirst) {
  const Model box = test::make_box(1, 0.10, 0.05, 0.02);
  EXPECT_NEAR(centre_of_mass(box).norm(), 0, 1e-9);
  auto rest = resting_orientations(box);
  ASSERT_TRUE(rest.ok()) << rest.message();
  ASSERT_EQ(rest->size(), 6u);
  for (int k = 0; k < 2; ++k) {  // the 0.2 x 0.1 faces: down = -+z, 5 cm from the centre to the nearest edge
    EXPECT_NEAR(std::abs((*rest)[k].down.z()), 1, 1e-9);
    EXPECT_NEAR((*rest)[k].support_offset_m, 0.02, 1e-6);
    EXPECT_NEAR((*rest)[k].margin_m, 0.05, 1e-6);
    EXPECT_NEAR((*rest)[k].face_area_m2, 0.02, 1e-6);
  }
  EXPECT_NEAR(std::abs((*rest)[5].down.x()), 1, 1e-9);  // the smallest faces last
}

TEST(Candidates, LeaningBoxDoesNotStandOnItsEnds) {
  // A 10 x 10 x 30 cm box sheared so its top is 25 cm to the side: the centre of mass lies outside both end
  // faces, so only the side faces are resting orientations.
  Model m = test::make_box(2, 0.05, 0.05, 0.15);
  for (auto& p : m.positions) p.x() += (p.z() + 0.15f) * (0.25f / 0.3f);
  m.normals.clear();
  ASSERT_TRUE(finalize_model(m, "leaning").ok());
  auto rest = resting_orientations(m);
  ASSERT_TRUE(rest.ok()) << rest.message();
  EXPECT_EQ(rest->size(), 4u);
  for (const auto& r : *rest) {
    EXPECT_LT(std::abs(r.down.z()), 0.99) << r.down.transpose();
    EXPECT_GT(r.margin_m, 0);
  }
}

TEST(Candidates, ShapeSymmetriesOfABoxButNotOfAWedge) {
  auto box = CandidateModel::create(test::make_box(6, 0.05, 0.04, 0.02));
  ASSERT_TRUE(box.ok()) << box.message();
  EXPECT_EQ(box->symmetries.size(), 3u);  // half turns about x, y and z
  Candidate c;
  c.model_id = 6;
  c.fitness = 0.9;
  c.T_cam_model = {Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix(),
                   Eigen::Vector3d(0.1, 0, 0.6)};
  const auto twins = symmetric_twins(c, *box);
  ASSERT_EQ(twins.size(), 3u);
  for (const Candidate& t : twins) {
    EXPECT_NEAR(Eigen::AngleAxisd(c.T_cam_model.R.transpose() * t.T_cam_model.R).angle(), M_PI, 1e-9);
    EXPECT_EQ(t.T_cam_model.t, c.T_cam_model.t);
    EXPECT_EQ(t.fitness, 0.9);
  }
  // The same box with its top sloping down to half height at +x: no half turn maps it onto itself.
  Model wedge = test::make_box(7, 0.05, 0.04, 0.02);
  for (auto& p : wedge.positions)
    if (p.x() > 0 && p.z() > 0) p.z() = 0;
  wedge.normals.clear();
  ASSERT_TRUE(finalize_model(wedge, "wedge").ok());
  auto w = CandidateModel::create(wedge);
  ASSERT_TRUE(w.ok()) << w.message();
  EXPECT_TRUE(w->symmetries.empty());
  EXPECT_TRUE(symmetric_twins(c, *w).empty());
}

TEST(Candidates, StartsStandOnThePlaneAndIcpFindsTheBox) {
  const Model box = test::make_box(3, 0.06, 0.04, 0.025);
  auto model = CandidateModel::create(box, {.voxel_m = 0.004});
  ASSERT_TRUE(model.ok()) << model.message();
  // A table 0.8 m below and in front of the camera, tilted; the box stands on it turned 40 degrees.
  Plane table;
  table.normal = Eigen::Vector3d(0, -0.8, -0.6).normalized();  // towards the camera (origin)
  const Eigen::Vector3d on_table(0.05, 0.3, 1.0);
  table.d = -table.normal.dot(on_table);
  const Eigen::Matrix3d R_rest = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d(0, 0, -1), -table.normal).toRotationMatrix();
  const Pose truth{Eigen::AngleAxisd(0.7, table.normal).toRotationMatrix() * R_rest, on_table + 0.025 * table.normal};
  // The scene: the model's camera-facing sample points at the true pose.
  std::vector<Eigen::Vector3f> seg;
  for (size_t i = 0; i < model->target.points().size(); ++i) {
    const Eigen::Vector3d x = truth * model->target.points()[i].cast<double>();
    if ((truth.R * model->target.normals()[i].cast<double>()).dot(x) < 0) seg.push_back(x.cast<float>());
  }
  const auto starts = start_poses(seg, *model, table, 12);
  EXPECT_EQ(starts.size(), 6u * 12u);
  for (const auto& s : starts) {
    double lowest = 1e9;
    for (const auto& v : box.positions) lowest = std::min(lowest, table.signed_distance(s * v.cast<double>()));
    EXPECT_NEAR(lowest, 0, 1e-6);
  }
  EXPECT_EQ(start_poses(seg, *model, std::nullopt, 12).size(), 24u);
  auto c = icp_candidates(seg, *model, table);
  ASSERT_TRUE(c.ok()) << c.message();
  ASSERT_FALSE(c->empty());
  ASSERT_LE(c->size(), 3u);
  // The box has a 180-degree symmetry about each axis: compare modulo it.
  double best = 1e9;
  for (const auto& S : {Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(-1, -1, 1), Eigen::Vector3d(-1, 1, -1), Eigen::Vector3d(1, -1, -1)}) {
    const Eigen::Matrix3d Rs = c->front().T_cam_model.R * S.asDiagonal();
    best = std::min(best, Eigen::AngleAxisd(Rs.transpose() * truth.R).angle());
  }
  EXPECT_LT(best * 180 / M_PI, 0.5);
  EXPECT_LT((c->front().T_cam_model.t - truth.t).norm(), 0.001);
  EXPECT_GT(c->front().fitness, 0.99);
  EXPECT_GT(c->front().model_coverage, 0.9);
}

TEST(Candidates, CoverageLeavesOutModelPointsHiddenBehindNearerOnes) {
  // Two 6 x 6 cm plates 3 cm apart, both facing the camera (normal +z, the camera on +z): the back one faces
  // it but is hidden behind the front one, as the inside of a mug is behind its near wall. The segment is what
  // a camera sees, the front plate; the coverage of the true pose counts the back plate only without the
  // z-buffer.
  Model m;
  m.id = 9;
  m.name = "plates";
  for (float z : {0.0f, -0.03f}) {
    const uint32_t first = static_cast<uint32_t>(m.positions.size());
    for (auto [x, y] : {std::pair{-0.03f, -0.03f}, {0.03f, -0.03f}, {0.03f, 0.03f}, {-0.03f, 0.03f}})
      m.positions.emplace_back(x, y, z), m.normals.emplace_back(0, 0, 1), m.colors.push_back({90, 90, 90, 255});
    for (uint32_t k : {0u, 1u, 2u, 0u, 2u, 3u}) m.indices.push_back(first + k);
  }
  ASSERT_TRUE(finalize_model(m, m.name).ok());
  auto model = CandidateModel::create(m, {.voxel_m = 0.004});
  ASSERT_TRUE(model.ok()) << model.message();
  // Model +z towards the camera: x stays, y and z flip; the front plate 0.5 m away.
  const Pose T{Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix(), {0, 0, 0.5}};
  std::vector<Eigen::Vector3f> seg;
  for (int i = 0; i <= 30; ++i)
    for (int j = 0; j <= 30; ++j) seg.emplace_back(-0.03f + 0.002f * i, -0.03f + 0.002f * j, 0.5f);
  CandidateParams p;
  auto with = refine_candidate(seg, *model, T, p);
  ASSERT_TRUE(with.ok()) << with.message();
  p.coverage_occlusion_cells = 0;
  auto without = refine_candidate(seg, *model, T, p);
  ASSERT_TRUE(without.ok()) << without.message();
  EXPECT_GT(with->model_coverage, 0.95);
  EXPECT_NEAR(without->model_coverage, 0.5, 0.05);
  EXPECT_NEAR(with->fitness, 1.0, 1e-9);
  // A segment prepared once (as the PPF refinements share it) gives the very same candidate, from a start off
  // the truth too.
  const Pose off{T.R, T.t + Eigen::Vector3d(0.003, -0.002, 0.004)};
  auto prepared = RefineSegment::create(seg, p);
  ASSERT_TRUE(prepared.ok()) << prepared.message();
  for (const Pose& start : {T, off}) {
    auto direct = refine_candidate(seg, *model, start, p);
    auto shared = refine_candidate(*prepared, *model, start, p);
    ASSERT_TRUE(direct.ok() && shared.ok());
    EXPECT_EQ(direct->T_cam_model.t, shared->T_cam_model.t);
    EXPECT_EQ(direct->T_cam_model.R, shared->T_cam_model.R);
    EXPECT_EQ(direct->fitness, shared->fitness);
    EXPECT_EQ(direct->inlier_rmse, shared->inlier_rmse);
    EXPECT_EQ(direct->model_coverage, shared->model_coverage);
    EXPECT_EQ(direct->iterations, shared->iterations);
  }
  EXPECT_NE(RefineSegment::create({{0, 0, 1}}, p).message().find("the segment has 1 points"), std::string::npos);
  p.coverage_occlusion_cells = -1;
  EXPECT_NE(p.validate().message().find("coverage_occlusion_cells"), std::string::npos);
}

TEST(Candidates, BadInput) {
  const Model box = test::make_box(3, 0.06, 0.04, 0.025);
  auto model = CandidateModel::create(box);
  ASSERT_TRUE(model.ok());
  auto e1 = icp_candidates({{0, 0, 1}}, *model, std::nullopt);
  ASSERT_FALSE(e1.ok());
  EXPECT_NE(e1.message().find("the segment has 1 points"), std::string::npos) << e1.message();
  CandidateParams p;
  p.fine_max_correspondence_m = -0.01;
  std::vector<Eigen::Vector3f> pts(20, Eigen::Vector3f(0, 0, 1));
  auto e2 = icp_candidates(pts, *model, std::nullopt, p);
  ASSERT_FALSE(e2.ok());
  EXPECT_NE(e2.message().find("fine_max_correspondence_m must be finite and > 0"), std::string::npos) << e2.message();
  p = {};
  p.rotations_about_normal = 0;
  EXPECT_NE(p.validate().message().find("rotations_about_normal must be >= 1"), std::string::npos);
  pts[5].z() = std::numeric_limits<float>::infinity();
  auto e3 = icp_candidates(pts, *model, std::nullopt);
  ASSERT_FALSE(e3.ok());
  EXPECT_NE(e3.message().find("segment point 5 is not finite"), std::string::npos) << e3.message();
  Model empty;
  auto e4 = CandidateModel::create(empty);
  ASSERT_FALSE(e4.ok());
  EXPECT_NE(e4.message().find("needs >= 4 vertices"), std::string::npos) << e4.message();
}
