// server/convert: protobuf <-> core round trips and the field-named errors, without a server.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>

#include "server/convert.hpp"

namespace hvs::server {
namespace {

using ::testing::HasSubstr;

Frame test_frame(int w = 32, int h = 24) {
  Frame f;
  f.camera = Camera{50, 52, 15.5, 11.5, w, h};
  f.depth = DepthImage(w, h);
  f.color = ColorImage(w, h);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      f.depth.at(u, v) = (u + v) % 7 == 0 ? 0.0f : 0.5f + 0.001f * static_cast<float>(u * v);
      f.color.at(u, v) = Rgb8{static_cast<uint8_t>(u * 7), static_cast<uint8_t>(v * 9), static_cast<uint8_t>(u + v)};
    }
  return f;
}

TEST(Convert, FrameRoundTripsRawAndPng) {
  const Frame f = test_frame();
  for (bool png : {false, true}) {
    FrameEncoding enc;
    enc.depth_png = png;
    enc.color_png = png;
    v1::Frame p;
    ASSERT_TRUE(to_proto(f, "cam0", enc, &p).ok());
    auto back = frame_of(p, {});
    ASSERT_TRUE(back.ok()) << back.problem().text();
    EXPECT_EQ(back->camera.fx, f.camera.fx);
    EXPECT_EQ(back->camera.cy, f.camera.cy);
    EXPECT_EQ(back->color.data, f.color.data);
    for (size_t i = 0; i < f.depth.data.size(); ++i)
      EXPECT_NEAR(back->depth.data[i], f.depth.data[i], png ? 0.5 * enc.depth_unit_m + 1e-6 : 0.0) << i;
  }
}

TEST(Convert, RawEncodingsStepsAndByteOrder) {
  v1::Frame p;
  ASSERT_TRUE(to_proto(test_frame(4, 2), "", {}, &p).ok());
  p.clear_color();
  v1::Image* d = p.mutable_depth()->mutable_raw();  // 16UC1 in 2 mm units, big-endian, padded rows
  d->set_encoding("16UC1");
  d->set_is_bigendian(1);
  d->set_step(10);
  std::string data(20, '\0');
  for (int v = 0; v < 2; ++v)
    for (int u = 0; u < 4; ++u) {
      const uint16_t raw = static_cast<uint16_t>(100 * (u + 1) + v);
      data[10 * v + 2 * u] = static_cast<char>(raw >> 8);
      data[10 * v + 2 * u + 1] = static_cast<char>(raw & 255);
    }
  d->set_data(data);
  p.set_depth_unit_m(0.002);
  p.mutable_camera_info()->set_width(4);
  p.mutable_camera_info()->set_height(2);
  v1::Image* c = p.mutable_color()->mutable_raw();
  c->set_width(4), c->set_height(2), c->set_encoding("bgr8"), c->set_step(12);
  std::string bgr(24, '\0');
  bgr[0] = 1, bgr[1] = 2, bgr[2] = 3;
  c->set_data(bgr);
  auto f = frame_of(p, {});
  ASSERT_TRUE(f.ok()) << f.problem().text();
  EXPECT_FLOAT_EQ(f->depth.at(2, 1), 301 * 0.002f);
  EXPECT_EQ(f->color.at(0, 0), (Rgb8{3, 2, 1}));
}

TEST(Convert, PosesBothForms) {
  const Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  const Pose pose{q.toRotationMatrix(), Eigen::Vector3d(0.1, -0.2, 0.9)};
  v1::Pose a;
  to_proto(pose, &a);
  v1::RigidTransform b;
  to_proto(pose, &b);
  auto pa = pose_of(a, "p");
  auto pb = pose_of(b, "t");
  ASSERT_TRUE(pa.ok() && pb.ok());
  EXPECT_LT((pa->R - pose.R).norm(), 1e-12);
  EXPECT_EQ(pb->R, pose.R);
  EXPECT_EQ(pb->t, pose.t);
  v1::RigidTransform short_t = b;
  short_t.mutable_t()->RemoveLast();
  EXPECT_THAT(pose_of(short_t, "x").problem().text(), HasSubstr("x.t: needs 3 numbers"));
  v1::RigidTransform mirror = b;
  for (int i = 0; i < 3; ++i) mirror.set_r(6 + i, -mirror.r(6 + i));
  EXPECT_THAT(pose_of(mirror, "x").problem().text(), HasSubstr("determinant"));
}

TEST(Convert, ModelIds) {
  EXPECT_EQ(*model_id_of("7", "f"), 7);
  EXPECT_EQ(*model_id_of("obj_000007", "f"), 7);
  EXPECT_EQ(class_id_of(7), "obj_000007");
  for (const char* bad : {"", "obj_", "-1", "7a", "99999999999", "obj_x"})
    EXPECT_FALSE(model_id_of(bad, "f").ok()) << bad;
}

TEST(Convert, RequestCapsAndFlattening) {
  v1::VerifyRequest r;
  ASSERT_TRUE(to_proto(test_frame(), "f", {}, r.mutable_frame()).ok());
  Hypothesis h;
  h.model_id = 3;
  h.T_cam_model.t = Eigen::Vector3d(0, 0, 0.6);
  to_proto(h, "a", r.add_detections());
  to_proto(h, "b", r.add_detections());
  *r.mutable_detections(1)->add_results() = r.detections(1).results(0);
  auto in = verify_input_of(r, {});
  ASSERT_TRUE(in.ok()) << in.problem().text();
  ASSERT_EQ(in->hypotheses.size(), 3u);
  EXPECT_EQ(in->hypotheses[2].field, "detections[1].results[1]");
  EXPECT_EQ(in->hypotheses[2].detection_id, "b");
  RequestLimits tight;
  tight.max_hypotheses = 2;
  auto over = verify_input_of(r, tight);
  ASSERT_FALSE(over.ok());
  EXPECT_EQ(over.problem().code, WireCode::ResourceExhausted);
  tight.max_hypotheses = 10;
  tight.max_pixels = 100;
  auto big = verify_input_of(r, tight);
  ASSERT_FALSE(big.ok());
  EXPECT_EQ(big.problem().code, WireCode::ResourceExhausted);
  EXPECT_THAT(big.problem().field, HasSubstr("frame"));
}

TEST(Convert, PointCloudsAndTheirErrors) {
  std::vector<Eigen::Vector3f> pts = {{1, 2, 3}, {4, 5, 6}, {-1, 0.5f, 2}};
  v1::ScanRequest r;
  to_proto(pts, r.mutable_cloud());
  to_proto(Pose{}, r.mutable_sensor_pose());
  auto in = scan_input_of(r, {});
  ASSERT_TRUE(in.ok()) << in.problem().text();
  ASSERT_EQ(in->points.size(), 3u);
  EXPECT_EQ(in->points[2], pts[2]);
  EXPECT_EQ(in->distance_threshold_m, 0.05);
  v1::ScanRequest no_z = r;
  no_z.mutable_cloud()->mutable_fields()->RemoveLast();
  EXPECT_THAT(scan_input_of(no_z, {}).problem().text(), HasSubstr("cloud.fields: no field named 'z'"));
  v1::ScanRequest short_data = r;
  short_data.mutable_cloud()->mutable_data()->resize(20);
  EXPECT_THAT(scan_input_of(short_data, {}).problem().text(), HasSubstr("cloud.data"));
  v1::ScanRequest nan = r;
  const float q = std::nanf("");
  std::memcpy(&(*nan.mutable_cloud()->mutable_data())[4], &q, 4);
  EXPECT_THAT(scan_input_of(nan, {}).problem().text(), HasSubstr("point 0 is not finite"));
  nan.mutable_cloud()->set_is_dense(false);  // allowed then, kept as NaN
  EXPECT_TRUE(scan_input_of(nan, {}).ok());
  v1::ScanRequest step = r;
  step.mutable_cloud()->set_point_step(8);
  EXPECT_THAT(scan_input_of(step, {}).problem().text(), HasSubstr("cloud.point_step"));
}

}  // namespace
}  // namespace hvs::server
