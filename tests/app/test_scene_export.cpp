// The verified scene as .glb (app/scene_export.hpp, `hvs verify --export-glb`): every exported file passes the
// Khronos glTF validator with no errors and reads back through hvs's own glTF reader with the same poses, on the
// bundled demo (textured and coloured glb models) and the real YCB-Video frame (vertex-coloured scans).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <fstream>

#include "pipeline/scene_export.hpp"
#include "core/glb_writer.hpp"
#include "core/bop.hpp"
#include "core/model_io.hpp"
#include "tests/support/cli.hpp"

namespace hvs {
namespace {

using nlohmann::json;
using test::run_cli;
using test::temp_dir;
using test::validate_gltf;

const std::string kDemo = std::string(HVS_SOURCE_DIR) + "/assets/demo";

void expect_valid(const std::string& file) {
  const test::CliRun v = validate_gltf(file);
  EXPECT_EQ(v.code, 0) << v.output;
  const auto line = v.output.find('{');
  ASSERT_NE(line, std::string::npos) << v.output;
  const json report = json::parse(v.output.substr(line));
  EXPECT_EQ(report.at("errors"), 0) << v.output;
}

TEST(SceneExport, DemoSceneIsValidGltfAndReadsBackWithTheSamePoses) {
  const auto dir = temp_dir("export_demo");
  const test::CliRun r = run_cli("verify --dataset " + kDemo + " --hypotheses " + kDemo + "/hypotheses.csv --out " +
                                 (dir / "results.csv").string() + " --export-glb " + (dir / "glb").string() +
                                 " --report " + (dir / "report.json").string() + " --backend cpu --no-progress");
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string file = (dir / "glb" / "000001_000001_scene.glb").string();
  ASSERT_TRUE(std::filesystem::exists(file)) << r.output;
  expect_valid(file);

  auto csv = read_bop_results(kDemo + "/hypotheses.csv");
  ASSERT_TRUE(csv.ok());
  auto nodes = read_gltf_nodes(file);
  ASSERT_TRUE(nodes.ok()) << nodes.message();
  int objects = 0, cameras = 0, points = 0;
  for (const GltfNodeInfo& n : *nodes) {
    if (n.camera >= 0) {
      ++cameras;
      EXPECT_TRUE(n.global.isIdentity(1e-12)) << "the camera sits at the glTF origin looking down -Z";
    }
    if (n.name == "observed_points") ++points;
    if (n.name.rfind("obj_", 0) != 0) continue;
    ++objects;
    const json extras = json::parse(n.extras_json);
    const int line = extras.at("hvs").at("line");
    const int obj = extras.at("hvs").at("obj_id");
    EXPECT_GT(extras.at("hvs").at("marginal").get<double>(), 0);
    const Pose back = pipeline::pose_from_exported(n.global);
    bool found = false;
    for (const BopResultRow& row : csv->rows) {
      if (row.line != line) continue;
      found = true;
      EXPECT_EQ(row.hypothesis.model_id, obj);
      EXPECT_LT((back.R - row.hypothesis.T_cam_model.R).norm(), 1e-9) << "line " << line;
      EXPECT_LT((back.t - row.hypothesis.T_cam_model.t).norm(), 1e-9) << "line " << line;
    }
    EXPECT_TRUE(found) << "line " << line;
  }
  EXPECT_EQ(objects, 4);  // the four accepted hypotheses, the duplicates and decoys left out
  EXPECT_EQ(cameras, 1);
  EXPECT_EQ(points, 1);
  // hvs's model loader takes triangle meshes only: it names the point cloud as the reason it refuses the scene.
  auto flat = load_gltf(file);
  ASSERT_FALSE(flat.ok());
  EXPECT_THAT(flat.message(), ::testing::HasSubstr("POINTS"));
  const json rep = json::parse(std::ifstream(dir / "report.json"));
  EXPECT_THAT(rep.at("images")[0].at("outputs").dump(), ::testing::HasSubstr("_scene.glb"));
  std::filesystem::remove_all(dir);
}

TEST(SceneExport, RealYcbvScansWithVertexColoursAreValidAndRoundTrip) {
  auto ds = open_bop_dataset(std::string(HVS_SHARED_DATA) + "/ycbv_sample");
  ASSERT_TRUE(ds.ok());
  auto frame = load_bop_frame(*ds, 2, 2);
  auto gt = read_scene_gt(ds->scene_dir(2) + "/scene_gt.json");
  ASSERT_TRUE(frame.ok() && gt.ok());
  std::vector<Model> models;
  for (const BopGtEntry& g : gt->at(2)) {
    auto m = load_bop_model(*ds, g.obj_id);
    ASSERT_TRUE(m.ok()) << m.message();
    models.push_back(std::move(*m));
  }
  std::vector<pipeline::ExportObject> objects;
  for (size_t i = 0; i < models.size(); ++i)
    objects.push_back({&models[i], gt->at(2)[i].T_cam_model, "obj_" + std::to_string(models[i].id),
                       json{{"obj_id", models[i].id}}});
  auto bytes = pipeline::encode_scene_glb(*frame, objects, json{{"note", "ground truth"}});
  ASSERT_TRUE(bytes.ok()) << bytes.message();
  const auto dir = temp_dir("export_ycbv");
  const std::string file = (dir / "ycbv.glb").string();
  ASSERT_TRUE(write_file_bytes(file, *bytes).ok());
  expect_valid(file);
  auto nodes = read_gltf_nodes(file);
  ASSERT_TRUE(nodes.ok()) << nodes.message();
  int matched = 0;
  for (const GltfNodeInfo& n : *nodes)
    for (size_t i = 0; i < objects.size(); ++i)
      if (n.name == objects[i].name) {
        const Pose back = pipeline::pose_from_exported(n.global);
        EXPECT_LT((back.R - objects[i].T_cam_model.R).norm(), 1e-9);
        EXPECT_LT((back.t - objects[i].T_cam_model.t).norm(), 1e-9);
        ++matched;
      }
  EXPECT_EQ(matched, 4);
  // Without the observed points the scene is a plain mesh file: hvs's model loader flattens it into one model
  // holding every object's triangles.
  pipeline::SceneExportParams no_points;
  no_points.points = false;
  auto meshes_only = pipeline::encode_scene_glb(*frame, objects, nullptr, no_points);
  ASSERT_TRUE(meshes_only.ok());
  ASSERT_TRUE(write_file_bytes(file, *meshes_only).ok());
  expect_valid(file);
  auto flat = load_gltf(file);
  ASSERT_TRUE(flat.ok()) << flat.message();
  size_t triangles = 0;
  for (const Model& m : models) triangles += m.triangle_count();
  EXPECT_EQ(flat->triangle_count(), triangles);
  std::filesystem::remove_all(dir);
}

TEST(SceneExport, BadInputIsAClearError) {
  Frame frame;
  frame.camera = {500, 500, 320, 240, 640, 480};
  Model m;
  m.name = "broken";
  Pose nan_pose;
  nan_pose.t.x() = std::nan("");
  auto r = pipeline::encode_scene_glb(frame, {{&m, nan_pose, "obj_1_line_7", nullptr}}, nullptr);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.message(), ::testing::HasSubstr("obj_1_line_7"));
  EXPECT_THAT(r.message(), ::testing::HasSubstr("non-finite"));
  auto none = pipeline::encode_scene_glb(frame, {{nullptr, Pose{}, "x", nullptr}}, nullptr);
  EXPECT_FALSE(none.ok());
  // an export folder that cannot be created: the image is still verified, the problem reported, exit code 1
  const auto dir = temp_dir("export_bad");
  { std::ofstream(dir / "file") << "x"; }
  const test::CliRun c = run_cli("verify --dataset " + kDemo + " --hypotheses " + kDemo + "/hypotheses.csv --out " +
                                 (dir / "results.csv").string() + " --export-glb " + (dir / "file" / "sub").string() +
                                 " --backend cpu --no-progress");
  EXPECT_EQ(c.code, 2) << c.output;
  EXPECT_THAT(c.output, ::testing::HasSubstr((dir / "file" / "sub").string()));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace hvs
