// BOP dataset reader: the LM-O, YCB-Video and PCL-milk samples, and damaged copies of them.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "core/bop.hpp"
#include "test_util.hpp"

namespace hvs {
namespace {
using test::data;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

const std::string kLmo = "bop_lmo_sample";

TEST(CoreBop, OpenLmoReadsModelsInfoInMetres) {
  Result<BopDataset> ds = open_bop_dataset(data(kLmo));
  ASSERT_TRUE(ds.ok()) << ds.message();
  ASSERT_EQ(ds->models_info.count(5), 1u);
  const BopModelInfo& mi = ds->models_info.at(5);
  EXPECT_EQ(mi.obj_id, 5);
  EXPECT_DOUBLE_EQ(mi.diameter, 0.201404);
  EXPECT_TRUE(mi.min.isApprox(Eigen::Vector3d(-0.0503958, -0.0908979, -0.096867)));
  EXPECT_TRUE(mi.size.isApprox(Eigen::Vector3d(0.1007916, 0.1817958, 0.193734)));
  EXPECT_EQ(ds->scene_ids(), std::vector<int>{2});
  EXPECT_EQ(ds->scene_dir(2), data(kLmo) + "/test/000002");
  EXPECT_EQ(ds->model_path(5), data(kLmo) + "/models/obj_000005.ply");
  Result<BopDataset> ycbv = open_bop_dataset(data("ycbv_sample"));
  ASSERT_TRUE(ycbv.ok()) << ycbv.message();
  EXPECT_EQ(ycbv->scene_ids(), (std::vector<int>{1, 2}));
  EXPECT_EQ(ycbv->models_info.size(), 7u);
}

TEST(CoreBop, SceneCameraAndGroundTruth) {
  Result<std::map<int, BopCameraEntry>> cam = read_scene_camera(data(kLmo + "/test/000002/scene_camera.json"));
  ASSERT_TRUE(cam.ok()) << cam.message();
  ASSERT_EQ(cam->count(3), 1u);
  const BopCameraEntry& c = cam->at(3);
  EXPECT_DOUBLE_EQ(c.camera.fx, 572.4114);
  EXPECT_DOUBLE_EQ(c.camera.fy, 573.57043);
  EXPECT_DOUBLE_EQ(c.camera.cx, 325.2611);
  EXPECT_DOUBLE_EQ(c.camera.cy, 242.04899);
  EXPECT_DOUBLE_EQ(c.depth_scale, 1.0);
  EXPECT_FALSE(c.T_cam_world.has_value());
  Result<std::map<int, BopCameraEntry>> ycam = read_scene_camera(data("ycbv_sample/test/000001/scene_camera.json"));
  ASSERT_TRUE(ycam.ok()) << ycam.message();
  EXPECT_DOUBLE_EQ(ycam->at(1).depth_scale, 0.1);
  EXPECT_DOUBLE_EQ(ycam->at(1).camera.fx, 1066.778);

  Result<std::map<int, std::vector<BopGtEntry>>> gt = read_scene_gt(data(kLmo + "/test/000002/scene_gt.json"));
  ASSERT_TRUE(gt.ok()) << gt.message();
  const std::vector<BopGtEntry>& g = gt->at(3);
  ASSERT_EQ(g.size(), 8u);
  std::vector<int> ids;
  for (const auto& e : g) ids.push_back(e.obj_id);
  EXPECT_EQ(ids, (std::vector<int>{1, 5, 6, 8, 9, 10, 11, 12}));
  // Same pose as the bop_toolkit results row of obj 5; t in metres.
  // R is stored with 8 digits (LM-O: |R^T R - I| up to 2e-3) and comes back as the nearest rotation.
  EXPECT_NEAR(g[1].T_cam_model.R(0, 1), 0.30725587, 1e-4);
  EXPECT_NEAR(g[1].T_cam_model.R(2, 0), -0.20257109, 1e-4);
  for (const auto& e : g) {
    EXPECT_TRUE((e.T_cam_model.R.transpose() * e.T_cam_model.R).isIdentity(1e-12));
    EXPECT_TRUE(e.T_cam_model.validate().ok());
  }
  EXPECT_TRUE(g[1].T_cam_model.t.isApprox(Eigen::Vector3d(0.13436598053, 0.04577287271, 0.96478389285), 1e-12));
  Result<BopResults> csv = read_bop_results(data(kLmo + "/test/000002/gt_rows_from_bop_toolkit_im3.csv"));
  ASSERT_TRUE(csv.ok()) << csv.message();
  for (size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(csv->rows[i].hypothesis.model_id, g[i].obj_id);
    EXPECT_TRUE(csv->rows[i].hypothesis.T_cam_model.R.isApprox(g[i].T_cam_model.R, 1e-9));
    EXPECT_TRUE(csv->rows[i].hypothesis.T_cam_model.t.isApprox(g[i].T_cam_model.t, 1e-9));
  }
  Result<std::map<int, std::vector<BopGtEntry>>> ygt = read_scene_gt(data("ycbv_sample/test/000002/scene_gt.json"));
  ASSERT_TRUE(ygt.ok()) << ygt.message();
  EXPECT_EQ(ygt->at(2).size(), 4u);
}

TEST(CoreBop, LmoFrameDepthInMetresAndRgbColour) {
  Result<BopDataset> ds = open_bop_dataset(data(kLmo));
  ASSERT_TRUE(ds.ok());
  Result<Frame> f = load_bop_frame(*ds, 2, 3);
  ASSERT_TRUE(f.ok()) << f.message();
  EXPECT_EQ(f->camera.width, 640);
  EXPECT_EQ(f->camera.height, 480);
  EXPECT_DOUBLE_EQ(f->camera.fx, 572.4114);
  EXPECT_TRUE(f->validate().ok());
  const cv::Mat raw = cv::imread(data(kLmo + "/test/000002/depth/000003.png"), cv::IMREAD_ANYDEPTH);
  ASSERT_EQ(raw.type(), CV_16UC1);
  const cv::Mat bgr = cv::imread(data(kLmo + "/test/000002/rgb/000003.png"), cv::IMREAD_COLOR);
  size_t valid = 0;
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      ASSERT_FLOAT_EQ(f->depth.at(u, v), static_cast<float>(raw.at<uint16_t>(v, u) * 1.0 / 1000.0));
      valid += f->depth.at(u, v) > 0;
    }
  EXPECT_NEAR(static_cast<double>(valid) / (640 * 480), 0.948, 0.001);  // README: 94.8 % valid
  // The can's projected centre (405, 269) lies on the can, about 0.96 m away.
  EXPECT_NEAR(f->depth.at(405, 269), 0.96, 0.05);
  for (auto [u, v] : {std::pair{0, 0}, {405, 269}, {639, 479}, {100, 300}}) {
    const cv::Vec3b c = bgr.at<cv::Vec3b>(v, u);
    EXPECT_EQ(f->color.at(u, v), (Rgb8{c[2], c[1], c[0]})) << u << "," << v;
  }
}

TEST(CoreBop, YcbvDepthScaleAndMilkFrame) {
  Result<BopDataset> ds = open_bop_dataset(data("ycbv_sample"));
  ASSERT_TRUE(ds.ok());
  Result<Frame> f = load_bop_frame(*ds, 2, 2);
  ASSERT_TRUE(f.ok()) << f.message();
  const cv::Mat raw = cv::imread(data("ycbv_sample/test/000002/depth/000002.png"), cv::IMREAD_ANYDEPTH);
  for (auto [u, v] : {std::pair{320, 240}, {100, 100}, {500, 400}})
    EXPECT_FLOAT_EQ(f->depth.at(u, v), static_cast<float>(raw.at<uint16_t>(v, u) * 0.1 / 1000.0));
  EXPECT_GT(f->depth.at(320, 240), 0.3f);
  EXPECT_LT(f->depth.at(320, 240), 2.0f);

  Result<BopDataset> milk = open_bop_dataset(data("pcl_milk_bop"));
  ASSERT_TRUE(milk.ok()) << milk.message();
  Result<Frame> m = load_bop_frame(*milk, 1, 0);
  ASSERT_TRUE(m.ok()) << m.message();
  size_t valid = 0;
  for (float d : m->depth.data) valid += d > 0;
  EXPECT_EQ(valid, 241407u);  // README: 241,407 valid px, 501-2063 mm
  EXPECT_DOUBLE_EQ(m->camera.cx, 319.5);
  Result<Model> model = load_bop_model(*milk, 1);
  ASSERT_TRUE(model.ok()) << model.message();
  EXPECT_EQ(model->kind, ModelKind::PointSet);
  EXPECT_NEAR(model->diameter, milk->models_info.at(1).diameter, 1e-4);
}

TEST(CoreBop, LoadModelByObjId) {
  Result<BopDataset> ds = open_bop_dataset(data(kLmo));
  ASSERT_TRUE(ds.ok());
  Result<Model> m = load_bop_model(*ds, 5);
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_EQ(m->id, 5);
  EXPECT_EQ(m->name, "obj_000005");
  EXPECT_NEAR(m->diameter, ds->models_info.at(5).diameter, 1e-4);
  EXPECT_THAT(load_bop_model(*ds, 6).message(), HasSubstr("obj_000006.ply: file does not exist"));
}

TEST(CoreBop, DepthAndColourPngRoundTrip) {
  test::TempDir dir;
  Result<DepthImage> d = read_depth_png(data("ycbv_sample/test/000001/depth/000001.png"), 0.1);
  ASSERT_TRUE(d.ok()) << d.message();
  for (double scale : {0.1, 1.0}) {
    ASSERT_TRUE(write_depth_png(dir.file("d.png"), *d, scale).ok());
    Result<DepthImage> back = read_depth_png(dir.file("d.png"), scale);
    ASSERT_TRUE(back.ok()) << back.message();
    ASSERT_EQ(back->width, d->width);
    float worst = 0;
    for (size_t i = 0; i < d->data.size(); ++i) worst = std::max(worst, std::abs(back->data[i] - d->data[i]));
    EXPECT_LE(worst, 0.5e-3 * scale + 1e-7) << "scale " << scale;
  }
  DepthImage far(4, 4, 70.0f);
  EXPECT_THAT(write_depth_png(dir.file("far.png"), far, 1.0).message(), HasSubstr("cannot be stored as 16-bit"));
  EXPECT_THAT(read_depth_png(dir.file("d.png"), 0).message(), HasSubstr("depth_scale must be finite and > 0"));

  Result<ColorImage> c = read_color_image(data(kLmo + "/test/000002/rgb/000003.png"));
  ASSERT_TRUE(c.ok()) << c.message();
  ASSERT_TRUE(write_color_png(dir.file("c.png"), *c).ok());
  Result<ColorImage> cb = read_color_image(dir.file("c.png"));
  ASSERT_TRUE(cb.ok());
  EXPECT_TRUE(cb->data == c->data);
  Result<ColorImage> jpg = read_color_image(data("open3d_testdata_rgbd/RGBD/color/00000.jpg"));
  ASSERT_TRUE(jpg.ok()) << jpg.message();
  EXPECT_EQ(jpg->width, 640);
  // A colour image is not a depth image.
  EXPECT_THAT(read_depth_png(dir.file("c.png"), 1.0).message(),
              HasSubstr("must be a 16-bit single-channel PNG, but it is 8-bit 3-channel"));
  EXPECT_THAT(read_color_image(dir.file("none.png")).message(), HasSubstr("none.png: image file does not exist"));
  test::write_bytes(dir.file("bad.png"), "\x89PNG\r\n\x1a\n garbage");
  EXPECT_THAT(read_color_image(dir.file("bad.png")).message(), HasSubstr("cannot decode the image"));
}

/// A writable copy of the LM-O sample.
std::string copy_lmo(const test::TempDir& dir) {
  const std::string root = dir.file("lmo");
  fs::copy(data(kLmo), root, fs::copy_options::recursive);
  for (const auto& e : fs::recursive_directory_iterator(root))
    fs::permissions(e.path(), fs::perms::owner_write, fs::perm_options::add);
  return root;
}

TEST(CoreBop, RejectsMissingAndInconsistentFiles) {
  test::TempDir dir;
  EXPECT_THAT(open_bop_dataset(dir.file("nowhere")).message(), HasSubstr("BOP dataset folder does not exist"));
  EXPECT_THAT(open_bop_dataset(data(kLmo), "train").message(), HasSubstr("split folder 'train' does not exist"));
  const std::string root = copy_lmo(dir);
  Result<BopDataset> ds = open_bop_dataset(root);
  ASSERT_TRUE(ds.ok()) << ds.message();
  const std::string scene = root + "/test/000002";
  EXPECT_THAT(load_bop_frame(*ds, 2, 4).message(), HasSubstr("scene_camera.json: has no entry for image 4"));
  EXPECT_THAT(load_bop_frame(*ds, 7, 3).message(), HasSubstr("000007/scene_camera.json: file does not exist"));

  // Colour image of another size than the depth image.
  ColorImage small(320, 240);
  ASSERT_TRUE(write_color_png(scene + "/rgb/000003.png", small).ok());
  EXPECT_THAT(load_bop_frame(*ds, 2, 3).message(), HasSubstr("colour image is 320x240 but the depth image is 640x480"));
  fs::remove(scene + "/rgb/000003.png");
  EXPECT_THAT(load_bop_frame(*ds, 2, 3).message(), HasSubstr("rgb/000003.png: colour image does not exist"));
  // Depth missing, then an 8-bit depth image.
  fs::remove(scene + "/depth/000003.png");
  EXPECT_THAT(load_bop_frame(*ds, 2, 3).message(), HasSubstr("depth/000003.png: image file does not exist"));
  ASSERT_TRUE(write_color_png(scene + "/depth/000003.png", small).ok());
  EXPECT_THAT(load_bop_frame(*ds, 2, 3).message(), HasSubstr("must be a 16-bit single-channel PNG"));

  // Broken JSON files.
  test::write_bytes(scene + "/scene_camera.json",
                    R"({"3": {"cam_K": [572.4, 0, 325.3, 0, 573.6, 242.0, 0, 0], "depth_scale": 1.0}})");
  EXPECT_THAT(read_scene_camera(scene + "/scene_camera.json").message(),
              HasSubstr("image 3: \"cam_K\" must be an array of 9 numbers"));
  test::write_bytes(scene + "/scene_camera.json", R"({"3": {"cam_K": [572.4, 2, 325.3, 0, 573.6, 242.0, 0, 0, 1]}})");
  EXPECT_THAT(read_scene_camera(scene + "/scene_camera.json").message(), HasSubstr("skew is not supported"));
  test::write_bytes(scene + "/scene_camera.json", R"({"3": {"cam_model": {}}})");
  EXPECT_THAT(read_scene_camera(scene + "/scene_camera.json").message(),
              HasSubstr("\"cam_model\" (BOP24 fisheye) is not supported"));
  test::write_bytes(scene + "/scene_camera.json", R"({"000003": {"cam_K": [1,0,1,0,1,1,0,0,1]}, "x": {}})");
  EXPECT_THAT(read_scene_camera(scene + "/scene_camera.json").message(),
              HasSubstr("key 'x' is not a non-negative integer id"));
  test::write_bytes(scene + "/scene_camera.json", "{\"3\": ");
  EXPECT_THAT(read_scene_camera(scene + "/scene_camera.json").message(), HasSubstr("scene_camera.json: invalid JSON"));
  test::write_bytes(scene + "/scene_gt.json",
                    R"({"3": [{"obj_id": 5, "cam_R_m2c": [1,0,0, 0,1,0, 0,0,2], "cam_t_m2c": [0,0,1000]}]})");
  EXPECT_THAT(read_scene_gt(scene + "/scene_gt.json").message(),
              HasSubstr("image 3 instance 0: rotation is not orthonormal"));
  test::write_bytes(scene + "/scene_gt.json", R"({"3": [{"cam_R_m2c": [1,0,0, 0,1,0, 0,0,1], "cam_t_m2c": [0,0,1]}]})");
  EXPECT_THAT(read_scene_gt(scene + "/scene_gt.json").message(), HasSubstr("\"obj_id\" is missing"));
  test::write_bytes(root + "/models/models_info.json", R"({"5": {"diameter": 201.4}})");
  EXPECT_THAT(open_bop_dataset(root).message(), HasSubstr("obj 5: \"min_x\" is missing or not a number"));

  // Paths never come from the JSON: image and object ids are integers, and the files are built from them
  // (rgb/000003.png, models/obj_000005.ply). A key that looks like a path is refused as a key.
  for (const char* key : {"../../etc/passwd", "/etc/passwd", "3/../../x", "%2e%2e"}) {
    test::write_bytes(scene + "/scene_camera.json", "{\"" + std::string(key) + "\": {\"cam_K\": [1,0,1,0,1,1,0,0,1]}}");
    EXPECT_THAT(read_scene_camera(scene + "/scene_camera.json").message(),
                HasSubstr("key '" + std::string(key) + "' is not a non-negative integer id"));
    test::write_bytes(scene + "/scene_gt.json", "{\"" + std::string(key) + "\": []}");
    EXPECT_THAT(read_scene_gt(scene + "/scene_gt.json").message(),
                HasSubstr("key '" + std::string(key) + "' is not a non-negative integer id"));
    test::write_bytes(root + "/models/models_info.json", "{\"" + std::string(key) + "\": {}}");
    EXPECT_THAT(open_bop_dataset(root).message(), HasSubstr("key '" + std::string(key) + "' is not a non-negative integer id"));
  }
}

}  // namespace
}  // namespace hvs
