// The polish (match/polish.hpp): a box seen on its top and front slides along its length unseen by
// point-to-plane ICP; the symmetric point-to-point polish pulls its outline back onto the segment's.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "match/candidates.hpp"
#include "match/polish.hpp"
#include "tests/support/test_models.hpp"

using namespace hvs;
using namespace hvs::match;

namespace {

// A 10 x 8 x 4 cm box 0.5 m in front of the camera, seen from 45 degrees above: its top and its -y face
// are visible, and model x (camera x) is parallel to both.
Pose box_pose() {
  const double s = std::sqrt(0.5);
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d(1, 0, 0);
  R.col(1) = Eigen::Vector3d(0, -s, s);
  R.col(2) = Eigen::Vector3d(0, -s, -s);
  return {R, Eigen::Vector3d(0.01, 0.02, 0.5)};
}

// The camera-facing points of a denser, different sample of the model at `T`: the segment.
std::vector<Eigen::Vector3f> segment_of(const Model& box, const Pose& T) {
  auto scene = CandidateModel::create(box, {.voxel_m = 0.0015, .lookup_cell_m = 0});
  EXPECT_TRUE(scene.ok()) << scene.message();
  std::vector<Eigen::Vector3f> out;
  for (size_t i = 0; i < scene->target.points().size(); ++i) {
    const Eigen::Vector3d x = T * scene->target.points()[i].cast<double>();
    if ((T.R * scene->target.normals()[i].cast<double>()).dot(x) < -0.3 * x.norm()) out.push_back(x.cast<float>());
  }
  return out;
}

}  // namespace

TEST(Polish, DefaultsAreValid) { EXPECT_TRUE(PolishParams{}.validate().ok()); }

TEST(Polish, PullsASlidBoxBackAlongTheDirectionPointToPlaneCannotSee) {
  const Model box = test::make_box(4, 0.05, 0.04, 0.02);
  auto model = CandidateModel::create(box, {.voxel_m = 0.0025, .lookup_cell_m = 0.002, .lookup_margin_m = 0.012});
  ASSERT_TRUE(model.ok()) << model.message();
  const Pose truth = box_pose();
  auto segment = IcpTarget::create(segment_of(box, truth), {}, 12);
  ASSERT_TRUE(segment.ok()) << segment.message();
  auto table = segment->with_lookup(0.002, 0.012);
  ASSERT_TRUE(table.ok()) << table.message();
  ASSERT_GT(table->points().size(), 1000u);

  Candidate slid;
  slid.model_id = 4;
  slid.T_cam_model = {truth.R, truth.t + Eigen::Vector3d(0.004, 0, 0)};  // 4 mm along the box's length
  // Point-to-plane refinement leaves the slide where it is: every visible face is parallel to it.
  auto refined = refine_candidate(segment_of(box, truth), *model, slid.T_cam_model);
  ASSERT_TRUE(refined.ok()) << refined.message();
  EXPECT_GT(std::abs(refined->T_cam_model.t.x() - truth.t.x()), 0.002);

  const Candidate polished = polish_candidate(*table, *model, slid);
  EXPECT_LT((polished.T_cam_model.t - truth.t).norm(), 0.0005);
  EXPECT_LT(Eigen::AngleAxisd(polished.T_cam_model.R.transpose() * truth.R).angle() * 180 / M_PI, 0.5);
  EXPECT_GT(polished.fitness, 0.99);
  EXPECT_LT(polished.inlier_rmse, 0.002);
}

TEST(Polish, FarMovesAndTooFewPairsLeaveTheCandidateAsItIs) {
  const Model box = test::make_box(5, 0.05, 0.04, 0.02);
  auto model = CandidateModel::create(box, {.voxel_m = 0.0025});
  ASSERT_TRUE(model.ok()) << model.message();
  const Pose truth = box_pose();
  auto segment = IcpTarget::create(segment_of(box, truth), {}, 12);
  ASSERT_TRUE(segment.ok());
  Candidate far;
  far.model_id = 5;
  far.fitness = 0.25;
  far.T_cam_model = {truth.R, truth.t + Eigen::Vector3d(0, 0, 0.2)};  // 20 cm away: no pairs at all
  const Candidate same = polish_candidate(*segment, *model, far);
  EXPECT_EQ(same.T_cam_model.t, far.T_cam_model.t);
  EXPECT_EQ(same.fitness, 0.25);
  PolishParams tight;
  tight.max_move_m = 0.001;  // the 4 mm correction is more than this allows
  Candidate slid = far;
  slid.T_cam_model = {truth.R, truth.t + Eigen::Vector3d(0.004, 0, 0)};
  EXPECT_EQ(polish_candidate(*segment, *model, slid, tight).T_cam_model.t, slid.T_cam_model.t);
  PolishParams bad;
  bad.min_view_cos = 1.5;
  EXPECT_FALSE(bad.validate().ok());
  EXPECT_EQ(polish_candidate(*segment, *model, slid, bad).T_cam_model.t, slid.T_cam_model.t);
}
