// Camera, Pose and Frame validation.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>

#include "core/camera.hpp"
#include "core/frame.hpp"
#include "core/hypothesis.hpp"
#include "core/pose.hpp"

namespace hvs {
namespace {
using ::testing::HasSubstr;

Camera kinect() { return Camera{572.4114, 573.57043, 325.2611, 242.04899, 640, 480}; }

TEST(CoreCamera, DefaultIsInvalidAndRealIntrinsicsAreValid) {
  EXPECT_FALSE(Camera{}.validate().ok());
  EXPECT_TRUE(kinect().validate().ok());
  Result<Camera> c = Camera::create(525, 525, 319.5, 239.5, 640, 480);
  ASSERT_TRUE(c.ok()) << c.message();
  EXPECT_EQ(c->width, 640);
}

TEST(CoreCamera, ValidateNamesTheProblem) {
  Camera c = kinect();
  c.fx = -1;
  EXPECT_THAT(c.validate().message(), HasSubstr("fx must be finite and > 0"));
  c = kinect();
  c.fy = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(c.validate().message(), HasSubstr("fy"));
  c = kinect();
  c.cx = std::numeric_limits<double>::infinity();
  EXPECT_THAT(c.validate().message(), HasSubstr("principal point"));
  c = kinect();
  c.width = 0;
  EXPECT_THAT(c.validate().message(), HasSubstr("image size 0x480"));
  c = kinect();
  c.height = Camera::kMaxSide + 1;
  EXPECT_FALSE(c.validate().ok());
  EXPECT_FALSE(Camera::create(0, 525, 319.5, 239.5, 640, 480).ok());
}

TEST(CoreCamera, CropShiftsThePrincipalPoint) {
  const Camera c = kinect().crop(100, 50, 64, 32);
  EXPECT_DOUBLE_EQ(c.cx, 225.2611);
  EXPECT_DOUBLE_EQ(c.cy, 192.04899);
  EXPECT_EQ(c.width, 64);
  EXPECT_EQ(c.height, 32);
  EXPECT_DOUBLE_EQ(c.fx, kinect().fx);
}

TEST(CorePose, FromRowMajorAndMatrix) {
  // LM-O scene 2 image 3, obj 5 (bop_toolkit results CSV), t in metres.
  const double R[9] = {0.94893088,  0.30725587,  -0.07208124, 0.24200515, -0.85502122,
                       -0.45872652, -0.20257109, 0.41784038,  -0.88568011};
  const double t[3] = {0.13436598053, 0.04577287271, 0.96478389285};
  const Pose p = Pose::from_row_major(R, t);
  EXPECT_DOUBLE_EQ(p.R(0, 1), 0.30725587);
  EXPECT_DOUBLE_EQ(p.R(1, 0), 0.24200515);
  EXPECT_DOUBLE_EQ(p.R(2, 2), -0.88568011);
  EXPECT_TRUE(p.validate().ok()) << p.validate().message();
  const Eigen::Matrix4d M = p.matrix();
  EXPECT_DOUBLE_EQ(M(0, 3), t[0]);
  EXPECT_DOUBLE_EQ(M(3, 3), 1.0);
  const Eigen::Vector3d x(0.01, -0.02, 0.03);
  EXPECT_LT(((p.inverse() * p) * x - x).norm(), 1e-5);  // R has 8 digits
  EXPECT_TRUE((M * x.homogeneous()).head<3>().isApprox(p * x));
}

TEST(CorePose, OrthonormalizedIsTheNearestRotation) {
  std::srand(5);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  Pose noisy{R + 1e-3 * Eigen::Matrix3d::Random(), Eigen::Vector3d(0.1, 0.2, 0.3)};
  EXPECT_FALSE(noisy.validate().ok());
  const Pose fixed = noisy.orthonormalized();
  EXPECT_TRUE(fixed.validate(1e-12).ok());
  EXPECT_LT((fixed.R - R).cwiseAbs().maxCoeff(), 2e-3);
  EXPECT_EQ(fixed.t, noisy.t);
  EXPECT_TRUE(Pose{}.orthonormalized().R.isIdentity(1e-15));
}

TEST(CorePose, ValidateRejectsNonRotations) {
  Pose p;
  EXPECT_TRUE(p.validate().ok());
  p.R(0, 0) = 1.00004;  // |R^T R - I| = 8e-5, within the default 1e-4
  EXPECT_TRUE(p.validate().ok());
  p.R(0, 0) = 1.01;
  EXPECT_THAT(p.validate().message(), HasSubstr("not orthonormal"));
  EXPECT_TRUE(p.validate(0.1).ok());
  p = Pose{};
  p.R(2, 2) = -1;  // a reflection
  EXPECT_THAT(p.validate().message(), HasSubstr("determinant"));
  p = Pose{};
  p.t.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(p.validate().message(), HasSubstr("non-finite"));
}

TEST(CoreFrame, ValidateChecksSizesAndDepth) {
  Frame f;
  f.camera = Camera{525, 525, 159.5, 119.5, 320, 240};
  f.depth = DepthImage(640, 480, 0.5f);
  EXPECT_EQ(f.validate().message(), "depth image is 640x480 but the camera says 320x240");
  f.depth = DepthImage(320, 240, 0.5f);
  EXPECT_TRUE(f.validate().ok()) << f.validate().message();  // colour may be empty
  f.color = ColorImage(640, 480);
  EXPECT_EQ(f.validate().message(), "colour image is 640x480 but the camera says 320x240");
  f.color = ColorImage(320, 240);
  EXPECT_TRUE(f.validate().ok());
  f.depth.at(7, 3) = -0.1f;
  EXPECT_THAT(f.validate().message(), HasSubstr("depth at pixel (7, 3)"));
  f.depth.at(7, 3) = std::numeric_limits<float>::infinity();
  EXPECT_THAT(f.validate().message(), HasSubstr("must be finite"));
  f.depth.at(7, 3) = 0;
  f.camera.fx = 0;
  EXPECT_THAT(f.validate().message(), HasSubstr("fx"));
}

}  // namespace
}  // namespace hvs
