// `hvs recognize` end to end, run as a user would, on the bundled demo (assets/demo): with its before frame
// (change detection), without it (support plane + clusters), and with bad inputs.
//
// A results row matches a ground-truth object (scene_gt.json) when it has the same obj_id, its translation is
// within 1 cm and its rotation within 10 degrees. Symmetries: the roller (obj 2) is a cylinder about its model y
// axis (the axle) and the same end for end, so only the line of that axis is compared (angle between the lines
// R_est * y and R_gt * y); the
// base (1), the cover (3) and the label box (4, whose label breaks its box symmetry) are compared with the full
// geodesic angle -- a box turned by 180 degrees is a wrong pose, not a symmetric one.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <Eigen/Geometry>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>

#include "core/bop.hpp"
#include "core/model_io.hpp"
#include "tests/support/cli.hpp"

namespace fs = std::filesystem;
using namespace hvs;
using ::testing::HasSubstr;
using nlohmann::json;

namespace {

using test::CliRun;

const std::string kDemo = std::string(HVS_SOURCE_DIR) + "/assets/demo";

json read_json(const fs::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}

CliRun timed(const std::string& args, const char* what) {
  const auto t0 = std::chrono::steady_clock::now();
  CliRun r = test::run_cli(args);
  std::printf("%s: %.1f s\n", what,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return r;
}

/// The demo (JSON, images and models copied, models dereferenced) in a temporary folder, without the before frame.
fs::path demo_copy(const fs::path& dir, bool with_before) {
  const fs::path root = dir / "demo";
  fs::create_directories(root / "models");
  for (const auto& e : fs::directory_iterator(kDemo + "/models"))
    fs::copy_file(fs::canonical(e.path()), root / "models" / e.path().filename());
  fs::copy_file(kDemo + "/camera.json", root / "camera.json");
  fs::copy(kDemo + "/test", root / "test", fs::copy_options::recursive);
  if (!with_before)
    for (const char* d : {"depth_before", "rgb_before"}) fs::remove_all(root / "test" / "000001" / d);
  return root;
}

struct Match {
  int rows = 0;
  std::set<int> matched;  ///< obj_ids of ground-truth objects with a matching row
  std::string detail;
};

/// Rows of results.csv against scene_gt.json, symmetries as the file comment says.
Match match_ground_truth(const fs::path& csv) {
  Match m;
  auto results = read_bop_results(csv.string());
  EXPECT_TRUE(results.ok()) << results.message();
  if (!results) return m;
  auto gt = read_scene_gt(kDemo + "/test/000001/scene_gt.json");
  EXPECT_TRUE(gt.ok());
  m.rows = static_cast<int>(results->rows.size());
  for (const BopResultRow& row : results->rows) {
    const Pose& e = row.hypothesis.T_cam_model;
    char buf[200];
    for (const BopGtEntry& g : gt->at(1)) {
      if (g.obj_id != row.hypothesis.model_id) continue;
      const double dt = (e.t - g.T_cam_model.t).norm();
      // The roller (obj 2) is a solid of revolution about its axle (y) and the same end for end: its axle as a line.
      const double dr = g.obj_id == 2
                            ? std::acos(std::clamp(std::abs((e.R * Eigen::Vector3d::UnitY()).dot(g.T_cam_model.R * Eigen::Vector3d::UnitY())), 0.0, 1.0))
                            : Eigen::AngleAxisd(e.R.transpose() * g.T_cam_model.R).angle();
      std::snprintf(buf, sizeof buf, "row obj %d score %.2f: %.1f mm, %.1f deg%s\n", g.obj_id, row.hypothesis.prior_score,
                    1e3 * dt, dr * 180 / M_PI, g.obj_id == 2 ? " (axis)" : "");
      m.detail += buf;
      if (dt < 0.01 && dr < 10 * M_PI / 180) m.matched.insert(g.obj_id);
    }
  }
  return m;
}

void expect_report_structure(const json& rep, const std::string& method) {
  ASSERT_EQ(rep.at("images").size(), 1u);
  const json& im = rep["images"][0];
  EXPECT_EQ(im.at("status"), "recognized");
  EXPECT_EQ(im.at("segmentation").at("method"), method);
  EXPECT_FALSE(im.at("segmentation").at("support_plane").is_null());
  ASSERT_GE(im.at("segments").size(), 4u);
  for (const json& s : im.at("segments")) {
    EXPECT_GT(s.at("pixels").get<int>(), 1000);
    for (const char* k : {"u0", "v0", "width", "height"}) EXPECT_TRUE(s.at("rect").contains(k));
    EXPECT_EQ(s.at("centroid_mm").size(), 3u);
  }
  ASSERT_FALSE(im.at("candidates").empty());
  for (const json& c : im.at("candidates")) {
    for (const char* k : {"segment", "obj_id", "fitness", "rmse_mm", "iterations", "generator", "cam_R_m2c"})
      EXPECT_TRUE(c.contains(k)) << k;
    EXPECT_THAT(c.at("generator").get<std::string>(), ::testing::AnyOf("icp", "ppf"));
  }
  // The verification entries are hvs verify's, `line` = candidate id.
  const json& ver = im.at("verification");
  EXPECT_EQ(ver.at("hypotheses").size(), im.at("candidates").size());
  const json& scene = im.at("scene");
  EXPECT_GT(scene.at("score").get<double>(), 5000);
  EXPECT_EQ(scene.at("members").size(), im.at("objects").size());
  EXPECT_EQ(scene.at("clutter_weight").get<double>(), 1.0);  // every path here has a support plane
  for (const json& o : im.at("objects"))
    EXPECT_TRUE(im.at("candidates").at(o.at("candidate").get<int>()).at("accepted").get<bool>());
  EXPECT_TRUE(rep.at("errors").empty()) << rep.at("errors").dump(1);
}

TEST(CliRecognize, DemoWithBeforeFrameOnTheCpu) {
  const fs::path dir = test::temp_dir("recognize_before");
  const CliRun r = timed("recognize --dataset " + kDemo + " --out " + (dir / "r.csv").string() + " --report " +
                             (dir / "r.json").string() + " --overlays " + (dir / "ov").string() +
                             " --export-glb " + (dir / "glb").string() + " --backend cpu --no-progress",
                         "recognize with the before frame (cpu)");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("scene 1 image 1: change_detection, 4 segment(s)"));
  const Match m = match_ground_truth(dir / "r.csv");
  std::printf("%s", m.detail.c_str());
  // All four parts (see README.md, "hvs recognize"), nothing else. The cover comes out 6-7 degrees off about its
  // arch's axis (an extruded arc slides onto itself under that turn), within the 10 degrees asked here.
  for (int obj : {1, 2, 3, 4}) EXPECT_TRUE(m.matched.count(obj)) << "obj " << obj << "\n" << m.detail;
  EXPECT_EQ(static_cast<size_t>(m.rows), m.matched.size()) << "no object that is not there\n" << m.detail;
  const json rep = read_json(dir / "r.json");
  expect_report_structure(rep, "change_detection");
  EXPECT_THAT(rep["images"][0]["segmentation"]["source"].get<std::string>(), HasSubstr("depth_before/000001.png"));
  EXPECT_EQ(rep["images"][0]["segmentation"]["support_plane"]["fitted_on"], "before");
  cv::Mat ov = cv::imread((dir / "ov" / "000001_000001_overlay.png").string());
  ASSERT_FALSE(ov.empty());
  EXPECT_EQ(ov.cols, 640);
  // The recognised scene as .glb: valid for the Khronos validator, one node per recognised object, at the pose
  // written to the results CSV.
  const std::string glb = (dir / "glb" / "000001_000001_scene.glb").string();
  const CliRun val = test::validate_gltf(glb);
  EXPECT_EQ(val.code, 0) << val.output;
  auto nodes = read_gltf_nodes(glb);
  ASSERT_TRUE(nodes.ok()) << nodes.message();
  auto rows = read_bop_results((dir / "r.csv").string());
  ASSERT_TRUE(rows.ok());
  int objects = 0;
  for (const GltfNodeInfo& n : *nodes) {
    if (n.name.rfind("obj_", 0) != 0) continue;
    ++objects;
    // Object nodes hang under the root diag(1, -1, -1) (glTF's axes): their camera-frame translation is
    // (x, -y, -z) of the global one.
    const Eigen::Vector3d t(n.global(0, 3), -n.global(1, 3), -n.global(2, 3));
    double best = 1e9;
    for (const BopResultRow& row : rows->rows) best = std::min(best, (row.hypothesis.T_cam_model.t - t).norm());
    EXPECT_LT(best, 1e-6) << n.name;
  }
  EXPECT_EQ(objects, m.rows);
  fs::remove_all(dir);
}

TEST(CliRecognize, DemoWithoutBeforeFrameUsesTheSupportPlane) {
  const fs::path dir = test::temp_dir("recognize_plane");
  const fs::path root = demo_copy(dir, false);
  const CliRun r = timed("recognize --dataset " + root.string() + " --out " + (dir / "r.csv").string() + " --report " +
                             (dir / "r.json").string() + " --backend cpu --no-progress",
                         "recognize on the support plane (cpu)");
  ASSERT_EQ(r.code, 0) << r.output;
  const Match m = match_ground_truth(dir / "r.csv");
  std::printf("%s", m.detail.c_str());
  // As with the before frame: all four parts.
  for (int obj : {1, 2, 3, 4}) EXPECT_TRUE(m.matched.count(obj)) << "obj " << obj << "\n" << m.detail;
  EXPECT_EQ(static_cast<size_t>(m.rows), m.matched.size()) << "no object that is not there\n" << m.detail;
  const json rep = read_json(dir / "r.json");
  expect_report_structure(rep, "plane");
  fs::remove_all(dir);
}

TEST(CliRecognize, OneModelOnVulkan) {
  const fs::path dir = test::temp_dir("recognize_gpu");
  const CliRun r = timed("recognize --dataset " + kDemo + " --models 1 --out " + (dir / "r.csv").string() +
                             " --report " + (dir / "r.json").string() + " --backend gpu --no-progress",
                         "recognize the base only (gpu)");
  ASSERT_EQ(r.code, 0) << r.output;
  const Match m = match_ground_truth(dir / "r.csv");
  EXPECT_TRUE(m.matched.count(1)) << m.detail;
  const json rep = read_json(dir / "r.json");
  EXPECT_NE(rep.at("device"), "cpu");
  fs::remove_all(dir);
}

TEST(CliRecognize, MissingBeforeFrameIsAnErrorNamingTheFile) {
  const fs::path dir = test::temp_dir("recognize_missing");
  const std::string missing = (dir / "nope.png").string();
  const CliRun r = test::run_cli("recognize --dataset " + kDemo + " --before " + missing + " --out " +
                                 (dir / "r.csv").string() + " --report " + (dir / "r.json").string() +
                                 " --backend cpu --no-progress");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr(missing));
  const json rep = read_json(dir / "r.json");
  ASSERT_EQ(rep.at("errors").size(), 1u);
  EXPECT_EQ(rep["errors"][0]["file"], missing);
  EXPECT_EQ(rep["images"][0]["status"], "failed");
  EXPECT_THAT(rep["images"][0]["error"].get<std::string>(), HasSubstr("does not exist"));
  fs::remove_all(dir);
}

TEST(CliRecognize, BeforeFrameOfTheWrongSizeIsAnError) {
  const fs::path dir = test::temp_dir("recognize_size");
  const std::string small = (dir / "small.png").string();
  ASSERT_TRUE(cv::imwrite(small, cv::Mat(240, 320, CV_16UC1, cv::Scalar(600))));
  const CliRun r = test::run_cli("recognize --dataset " + kDemo + " --before " + small + " --out " +
                                 (dir / "r.csv").string() + " --report " + (dir / "r.json").string() +
                                 " --backend cpu --no-progress");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr(small + ": the before frame is 320x240 but the frame is 640x480"));
  const json rep = read_json(dir / "r.json");
  ASSERT_EQ(rep.at("errors").size(), 1u);
  EXPECT_EQ(rep["errors"][0]["file"], small);
  EXPECT_EQ(rep["summary"]["images_failed"], 1);
  auto rows = read_bop_results((dir / "r.csv").string());
  ASSERT_TRUE(rows.ok());
  EXPECT_TRUE(rows->rows.empty());
  fs::remove_all(dir);
}

TEST(CliRecognize, UnknownModelAndMalformedWorldAreReportedAndTheRestIsDone) {
  const fs::path dir = test::temp_dir("recognize_bad");
  const fs::path root = demo_copy(dir, false);
  const std::string world = (dir / "world.glb").string();
  std::ofstream(world) << "not a glb";
  const CliRun r = test::run_cli("recognize --dataset " + root.string() + " --models 1,77 --world " + world +
                                 " --out " + (dir / "r.csv").string() + " --report " + (dir / "r.json").string() +
                                 " --backend cpu --no-progress");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("unknown obj_id 77"));
  EXPECT_THAT(r.output, HasSubstr(world));
  const json rep = read_json(dir / "r.json");
  EXPECT_EQ(rep.at("errors").size(), 2u) << rep.at("errors").dump(1);
  EXPECT_EQ(rep["images"][0]["status"], "recognized");
  EXPECT_EQ(rep["images"][0]["segmentation"]["method"], "plane");  // the world could not be used
  EXPECT_TRUE(match_ground_truth(dir / "r.csv").matched.count(1));
  fs::remove_all(dir);
}

TEST(CliRecognize, BeforeFrameHasTheSameNoiseWhereNothingChanged) {
  const std::string scene = kDemo + "/test/000001/";
  cv::Mat a = cv::imread(scene + "depth/000001.png", cv::IMREAD_ANYDEPTH);
  cv::Mat b = cv::imread(scene + "depth_before/000001.png", cv::IMREAD_ANYDEPTH);
  ASSERT_FALSE(a.empty());
  ASSERT_EQ(a.size(), b.size());
  long both = 0, equal = 0, nearer = 0;
  for (int v = 0; v < a.rows; ++v)
    for (int u = 0; u < a.cols; ++u) {
      const int x = a.at<uint16_t>(v, u), y = b.at<uint16_t>(v, u);
      if (!x || !y) continue;
      ++both, equal += x == y, nearer += y - x > 10;
    }
  // The objects cover about 9 % of the image; everywhere else the same random stream gives the same depth.
  EXPECT_GT(static_cast<double>(equal) / both, 0.88);
  EXPECT_GT(nearer, 20000);
}

TEST(CliRecognize, MissingDatasetIsExitCode2) {
  const fs::path dir = test::temp_dir("recognize_nodata");
  const CliRun r = test::run_cli("recognize --dataset " + (dir / "none").string() + " --out " +
                                 (dir / "r.csv").string() + " --report " + (dir / "r.json").string() + " --no-progress");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr((dir / "none").string()));
  EXPECT_EQ(read_json(dir / "r.json").at("errors").size(), 1u);
  fs::remove_all(dir);
}

}  // namespace
