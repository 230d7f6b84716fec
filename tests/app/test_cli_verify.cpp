// `hvs verify` and `hvs synth` end to end, run as a user would: the bundled demo (true hypotheses accepted,
// decoys rejected, every output checked), each kind of bad input reported with its row or file while the other
// images are still verified, the real LM-O frame, and the synthetic demo frame reproduced by `hvs synth`.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>

#include "core/bop.hpp"

#include "tests/support/cli.hpp"

namespace fs = std::filesystem;
using namespace hvs;
using ::testing::HasSubstr;
using ::testing::Not;
using nlohmann::json;

namespace {

using test::CliRun;

CliRun run(const std::string& args) { return test::run_cli(args); }

fs::path temp_dir(const std::string& name) { return test::temp_dir("verify_" + name); }

json read_json(const fs::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

const std::string kDemo = std::string(HVS_SOURCE_DIR) + "/assets/demo";
const std::string kLmo = std::string(HVS_SHARED_DATA) + "/bop_lmo_sample";
// hypotheses.csv of the demo (tools/make_demo_scene.cpp): the lines holding the true poses; the others are decoys.
const std::set<int> kDemoTrueLines = {2, 5, 8, 11};
const std::set<int> kDemoDuplicateLines = {4, 10};  // pass alone; the scene search drops them (collisions)
constexpr int kDemoRows = 11;

/// The line -> hypothesis entries of an image of a report.
std::map<int, json> by_line(const json& image) {
  std::map<int, json> out;
  for (const json& h : image.at("hypotheses")) out[h.at("line").get<int>()] = h;
  return out;
}

void expect_demo_verified(const fs::path& dir, const CliRun& r) {
  ASSERT_EQ(r.code, 0) << r.output;
  // results.csv: exactly the true hypotheses, with the verification score and one time per image.
  auto results = hvs::read_bop_results((dir / "results.csv").string());
  ASSERT_TRUE(results.ok()) << results.message();
  EXPECT_TRUE(results->errors.empty());
  auto hyps = hvs::read_bop_results(kDemo + "/hypotheses.csv");
  ASSERT_TRUE(hyps.ok());
  ASSERT_EQ(static_cast<int>(hyps->rows.size()), kDemoRows);
  ASSERT_EQ(results->rows.size(), kDemoTrueLines.size()) << slurp(dir / "results.csv");
  std::set<int> matched;
  for (const hvs::BopResultRow& row : results->rows) {
    EXPECT_EQ(row.scene_id, 1);
    EXPECT_EQ(row.im_id, 1);
    EXPECT_GT(row.hypothesis.prior_score, 0.8);
    EXPECT_LE(row.hypothesis.prior_score, 1.0);
    EXPECT_GT(row.time, 0);
    EXPECT_EQ(row.time, results->rows[0].time) << "time must be the same for every row of an image";
    for (const hvs::BopResultRow& h : hyps->rows)
      if (h.hypothesis.model_id == row.hypothesis.model_id &&
          (h.hypothesis.T_cam_model.t - row.hypothesis.T_cam_model.t).norm() < 1e-6 &&
          (h.hypothesis.T_cam_model.R - row.hypothesis.T_cam_model.R).norm() < 1e-6)
        matched.insert(h.line);
  }
  EXPECT_EQ(matched, kDemoTrueLines);

  // report.json: every hypothesis with its evidence and verdict.
  const json rep = read_json(dir / "report.json");
  ASSERT_EQ(rep.at("images").size(), 1u);
  const json& im = rep["images"][0];
  EXPECT_EQ(im.at("status"), "verified");
  EXPECT_GT(im.at("time_s").get<double>(), 0);
  const auto lines = by_line(im);
  ASSERT_EQ(static_cast<int>(lines.size()), kDemoRows);
  for (const auto& [line, h] : lines) {
    SCOPED_TRACE("line " + std::to_string(line));
    const bool truth = kDemoTrueLines.count(line) > 0;
    EXPECT_EQ(h.at("verdict"), truth ? "accepted" : "rejected") << h.dump(1);
    EXPECT_EQ(h.at("accepted").get<bool>(), truth);
    EXPECT_EQ(h.at("reason") == "accepted", truth);
    EXPECT_FALSE(h.at("detail").get<std::string>().empty());
    EXPECT_TRUE(h.at("photometric").get<bool>());
    EXPECT_EQ(h.at("cam_R_m2c").size(), 9u);
    EXPECT_EQ(h.at("cam_t_m2c").size(), 3u);
    const json& e = h.at("evidence");
    for (const char* k : {"rendered_px", "no_depth_px", "inlier_px", "occluded_px", "conflict_px", "hue_px",
                          "hue_agree_px", "gray_px", "hue_sum", "gray_sum", "score_sum"})
      EXPECT_TRUE(e.contains(k)) << k;
    // Hue agreement (verify/verdict.hpp) is judged where the hue consistency is, as a share of the hue pixels.
    EXPECT_EQ(h.at("hue_agreement").is_null(), h.at("hue_consistency").is_null());
    if (!h.at("hue_agreement").is_null()) {
      EXPECT_DOUBLE_EQ(h.at("hue_agreement").get<double>(),
                       e.at("hue_agree_px").get<double>() / e.at("hue_px").get<double>());
    }
    // A decoy the cascade rejected coarsely (verify/cascade.hpp) has its evidence on that grid and no sites.
    const int coarse = h.at("coarse_stride").get<int>();
    EXPECT_GT(e.at("rendered_px").get<int>() * std::max(1, coarse * coarse), 500);
    EXPECT_EQ(h.at("sites").empty(), coarse > 0);
    if (coarse > 0) {
      EXPECT_FALSE(truth);
    }
    for (const json& s : h.at("sites")) {
      EXPECT_TRUE(s.contains("visibility"));
      if (s.at("visibility") == "visible") {
        EXPECT_TRUE(s.at("ncc").is_number());
      }
    }
  }
  // The label box turned by 180 degrees agrees in depth and colour: only its correlation sites reject it.
  EXPECT_EQ(lines.at(12).at("reason"), "site_below_threshold");
  // The duplicate detections pass on their own; the scene search rejects them for colliding with the truth.
  for (int line : kDemoDuplicateLines) {
    SCOPED_TRACE("duplicate line " + std::to_string(line));
    EXPECT_TRUE(lines.at(line).at("passed_alone").get<bool>());
    EXPECT_EQ(lines.at(line).at("reason"), "collision");
    EXPECT_TRUE(lines.at(line).at("marginal").is_null());
    EXPECT_FALSE(lines.at(line).at("collides_with_lines").empty());
  }
  for (int line : kDemoTrueLines) EXPECT_GT(lines.at(line).at("marginal").get<double>(), 1000) << line;
  EXPECT_EQ(rep.at("search"), "exhaustive");
  const json& scene = im.at("scene");
  EXPECT_EQ(scene.at("members_lines"), json(std::vector<int>(kDemoTrueLines.begin(), kDemoTrueLines.end())));
  EXPECT_EQ(scene.at("collisions_lines"), json::parse("[[2, 4], [8, 10]]"));
  EXPECT_EQ(scene.at("groups").size(), 4u);
  for (const json& g : scene.at("groups")) EXPECT_TRUE(g.at("exact").get<bool>());
  EXPECT_GT(scene.at("score").get<double>(), 10000);
  EXPECT_TRUE(scene.at("terms").at("consistent").get<bool>());
  EXPECT_EQ(rep.at("summary").at("accepted"), 4);
  EXPECT_EQ(rep.at("summary").at("rejected"), 7);
  EXPECT_TRUE(rep.at("errors").empty());

  for (const char* f : {"000001_000001_overlay.png", "000001_000001_depth_error.png"}) {
    cv::Mat img = cv::imread((dir / f).string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(img.empty()) << f;
    EXPECT_EQ(img.cols, 640);
    EXPECT_EQ(img.rows, 480);
  }
  // stdout: one table row per hypothesis.
  EXPECT_THAT(r.output, HasSubstr("scene 1 image 1: 11 hypotheses, 4 accepted"));
}

TEST(CliVerify, DemoAcceptsTheTrueHypothesesAndRejectsTheDecoysOnTheCpu) {
  const fs::path dir = temp_dir("demo_cpu");
  const CliRun r = run("verify --dataset " + kDemo + " --hypotheses " + kDemo + "/hypotheses.csv --out " +
                       (dir / "results.csv").string() + " --report " + (dir / "report.json").string() +
                       " --overlays " + dir.string() + " --backend cpu --no-progress");
  expect_demo_verified(dir, r);
  EXPECT_EQ(read_json(dir / "report.json").at("backend"), "cpu");
  fs::remove_all(dir);
}

TEST(CliVerify, DemoOnVulkanGivesTheSameVerdictsAsTheCpuReference) {
  const fs::path dir = temp_dir("demo_gpu");
  for (const char* b : {"gpu", "cpu"}) {
    const fs::path d = dir / b;
    fs::create_directories(d);
    const CliRun r = run("verify --dataset " + kDemo + " --hypotheses " + kDemo + "/hypotheses.csv --out " +
                         (d / "results.csv").string() + " --report " + (d / "report.json").string() +
                         " --overlays " + d.string() + " --backend " + b + " --no-progress");
    SCOPED_TRACE(b);
    expect_demo_verified(d, r);
  }
  const auto g = by_line(read_json(dir / "gpu" / "report.json")["images"][0]);
  const auto c = by_line(read_json(dir / "cpu" / "report.json")["images"][0]);
  for (const auto& [line, h] : g) {
    SCOPED_TRACE("line " + std::to_string(line));
    EXPECT_EQ(h.at("reason"), c.at(line).at("reason"));
    // Vulkan's rasteriser and the reference may disagree on a few silhouette pixels.
    const double n = c.at(line).at("evidence").at("rendered_px").get<double>();
    EXPECT_NEAR(h.at("evidence").at("rendered_px").get<double>(), n, 2 + 0.002 * n);
    EXPECT_NEAR(h.at("score").get<double>(), c.at(line).at("score").get<double>(), 0.005);
  }
  fs::remove_all(dir);
}

TEST(CliVerify, WithoutTheSceneSearchTheDuplicatesAreAcceptedToo) {
  const fs::path dir = temp_dir("demo_none");
  const CliRun r = run("verify --dataset " + kDemo + " --hypotheses " + kDemo + "/hypotheses.csv --out " +
                       (dir / "results.csv").string() + " --report " + (dir / "report.json").string() +
                       " --backend cpu --search none --no-progress");
  ASSERT_EQ(r.code, 0) << r.output;
  const json rep = read_json(dir / "report.json");
  const auto lines = by_line(rep.at("images")[0]);
  EXPECT_FALSE(rep.at("images")[0].contains("scene"));
  for (int line : kDemoDuplicateLines) EXPECT_EQ(lines.at(line).at("verdict"), "accepted") << line;
  EXPECT_EQ(rep.at("summary").at("accepted"), 6);
  // and with the support plane estimated from the frame and the clutter term on, the scene is the same
  const CliRun s = run("verify --dataset " + kDemo + " --hypotheses " + kDemo + "/hypotheses.csv --out " +
                       (dir / "results.csv").string() + " --report " + (dir / "report.json").string() +
                       " --backend cpu --support estimate --clutter-weight 0.5 --no-progress");
  ASSERT_EQ(s.code, 0) << s.output;
  const json rs = read_json(dir / "report.json");
  EXPECT_FALSE(rs.at("images")[0].at("scene").at("support_plane").is_null());
  EXPECT_EQ(rs.at("images")[0].at("scene").at("members_lines"),
            json(std::vector<int>(kDemoTrueLines.begin(), kDemoTrueLines.end())));
  const CliRun bad = run("verify --dataset " + kDemo + " --hypotheses " + kDemo + "/hypotheses.csv --out " +
                         (dir / "results.csv").string() + " --backend cpu --support 0,0,0,1 --no-progress");
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.output, HasSubstr("--support"));
  fs::remove_all(dir);
}

TEST(CliVerify, SceneAndImageFilters) {
  const fs::path dir = temp_dir("filter");
  const std::string base = "verify --dataset " + kDemo + " --hypotheses " + kDemo + "/hypotheses.csv --backend cpu " +
                           "--no-progress --out " + (dir / "r.csv").string() + " --report " +
                           (dir / "r.json").string();
  CliRun r = run(base + " --scene 1 --im-id 1");
  EXPECT_EQ(r.code, 0) << r.output;
  r = run(base + " --im-id 2");
  EXPECT_EQ(r.code, 2) << r.output;  // nothing to do
  EXPECT_THAT(r.output, HasSubstr("no usable hypotheses"));
  EXPECT_THAT(r.output, HasSubstr("image 2"));
  const json rep = read_json(dir / "r.json");
  EXPECT_TRUE(rep.at("images").empty());
  EXPECT_EQ(rep.at("errors").size(), 1u);
  auto results = hvs::read_bop_results((dir / "r.csv").string());
  ASSERT_TRUE(results.ok());
  EXPECT_TRUE(results->rows.empty());
  fs::remove_all(dir);
}

TEST(CliVerify, ModelsRepairedAtLoadAreNamedInAWarning) {
  // hv_synthetic_dev's L-bracket (5) and bunny (8) are inside out (core/model.hpp orient_mesh_outward); the
  // other models are not mentioned. Scene 1 has hypotheses of all three.
  const std::string data = std::string(HVS_SHARED_DATA) + "/hv_synthetic_dev";
  const fs::path dir = temp_dir("repaired");
  const CliRun r = run("verify --dataset " + data + "/dataset --hypotheses " + data + "/hypotheses.csv --scene 1 " +
                       "--backend cpu --no-progress --out " + (dir / "r.csv").string());
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("hvs verify: warning: " + data + "/dataset/models/obj_000005.ply: the mesh was inside out"));
  EXPECT_THAT(r.output, HasSubstr("obj_000008.ply: the mesh was inside out"));
  EXPECT_THAT(r.output, Not(HasSubstr("obj_000001.ply:")));
  fs::remove_all(dir);
}

TEST(CliVerify, MissingDatasetOrHypothesesFileIsExitCode2) {
  const fs::path dir = temp_dir("missing");
  CliRun r = run("verify --dataset " + (dir / "nope").string() + " --hypotheses x.csv --out " +
                 (dir / "r.csv").string() + " --report " + (dir / "r.json").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.output, HasSubstr((dir / "nope").string()));
  EXPECT_THAT(read_json(dir / "r.json").at("errors")[0].at("message").get<std::string>(),
              HasSubstr((dir / "nope").string()));
  r = run("verify --dataset " + kDemo + " --hypotheses " + (dir / "none.csv").string() + " --out " +
          (dir / "r.csv").string() + " --backend cpu");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.output, HasSubstr("none.csv"));
  fs::remove_all(dir);
}

/// A BOP dataset in a temporary folder built from the real LM-O frame (links, never copies in the repository):
/// image 3 = the real frame; image 4 = its depth with a half-size colour image; image 5 = no depth image;
/// image 6 = the real frame again.
fs::path make_broken_lmo(const fs::path& dir) {
  const fs::path root = dir / "lmo", scene = root / "test" / "000002";
  fs::create_directories(root / "models");
  fs::create_directories(scene / "rgb");
  fs::create_directories(scene / "depth");
  fs::create_symlink(kLmo + "/models/obj_000005.ply", root / "models" / "obj_000005.ply");
  fs::create_symlink(kLmo + "/models/models_info.json", root / "models" / "models_info.json");
  const std::string src = kLmo + "/test/000002";
  for (const char* im : {"000003", "000006"}) {
    fs::create_symlink(src + "/rgb/000003.png", scene / "rgb" / (std::string(im) + ".png"));
    fs::create_symlink(src + "/depth/000003.png", scene / "depth" / (std::string(im) + ".png"));
  }
  fs::create_symlink(src + "/depth/000003.png", scene / "depth" / "000004.png");
  cv::Mat rgb = cv::imread(src + "/rgb/000003.png", cv::IMREAD_COLOR), half;
  cv::resize(rgb, half, {rgb.cols / 2, rgb.rows / 2});
  cv::imwrite((scene / "rgb" / "000004.png").string(), half);
  fs::create_symlink(src + "/rgb/000003.png", scene / "rgb" / "000005.png");
  const std::string cam = R"({"cam_K": [572.4114, 0.0, 325.2611, 0.0, 573.57043, 242.04899, 0.0, 0.0, 1.0],)"
                          R"( "depth_scale": 1.0})";
  std::ofstream(scene / "scene_camera.json")
      << "{\"3\": " << cam << ", \"4\": " << cam << ", \"5\": " << cam << ", \"6\": " << cam << "}\n";
  return root;
}

/// The can's ground-truth row of LM-O image 3 (bop_toolkit's GT results file), without "2,3,5,".
std::string can_row_rest() {
  std::ifstream gt(kLmo + "/test/000002/gt_rows_from_bop_toolkit_im3.csv");
  std::string line;
  while (std::getline(gt, line))
    if (line.rfind("2,3,5,", 0) == 0) return line.substr(6);
  return {};
}

TEST(CliVerify, EachBadInputIsReportedByRowOrFileAndTheOtherImagesAreVerified) {
  const fs::path dir = temp_dir("bad");
  const fs::path root = make_broken_lmo(dir);
  const std::string rest = can_row_rest();
  ASSERT_FALSE(rest.empty());
  std::ofstream(dir / "h.csv") << "scene_id,im_id,obj_id,score,R,t,time\n"
                               << "2,3,5," << rest << "\n"                                          // 2: good
                               << "2,3,7," << rest << "\n"                                          // 3: no model
                               << "2,3,5,1.0,1.2 0 0 0 1 0 0 0 1,0 0 900,-1\n"                      // 4: not a rotation
                               << "2,3,5,1.0,1 0 0 0 1 0 0 0 1,0 nan 900,-1\n"                      // 5: NaN
                               << "2,3,5,1.0,1 0 0 0 1 0 0 0 1,0 0 900\n"                           // 6: 6 fields
                               << "2,4,5," << rest << "\n"                                          // 7: size mismatch
                               << "2,5,5," << rest << "\n"                                          // 8: no depth image
                               << "2,6,5," << rest << "\n";                                         // 9: good
  const CliRun r = run("verify --dataset " + root.string() + " --hypotheses " + (dir / "h.csv").string() + " --out " +
                       (dir / "out" / "results.csv").string() + " --report " + (dir / "out" / "report.json").string() +
                       " --overlays " + (dir / "out").string() + " --backend cpu --no-progress");
  EXPECT_EQ(r.code, 1) << r.output;  // some inputs skipped, the rest verified
  const std::string csv = (dir / "h.csv").string();
  const std::string messages[] = {
      "line 3: unknown obj_id 7",
      csv + ":4: R: ",
      csv + ":5: t contains a non-finite number",
      csv + ":6: expected 7 comma-separated fields, got 6",
      (root / "test" / "000002" / "rgb" / "000004.png").string() + ": colour image is 320x240 but the depth image is "
                                                                    "640x480",
      (root / "test" / "000002" / "depth" / "000005.png").string(),
  };
  for (const std::string& m : messages) EXPECT_THAT(r.output, HasSubstr(m));

  const json rep = read_json(dir / "out" / "report.json");
  std::string errors;
  for (const json& e : rep.at("errors")) errors += e.at("message").get<std::string>() + "\n";
  for (const std::string& m : messages) EXPECT_THAT(errors, HasSubstr(m));
  std::set<int> error_lines;
  for (const json& e : rep.at("errors"))
    if (e.contains("line")) error_lines.insert(e["line"].get<int>());
  EXPECT_EQ(error_lines, (std::set<int>{3, 4, 5, 6}));

  std::map<int, json> images;
  for (const json& im : rep.at("images")) images[im.at("im_id").get<int>()] = im;
  ASSERT_EQ(images.size(), 4u);
  for (int im : {3, 6}) {
    SCOPED_TRACE("image " + std::to_string(im));
    EXPECT_EQ(images[im].at("status"), "verified");
    const auto lines = by_line(images[im]);
    const int can = im == 3 ? 2 : 9;  // verified (its verdict is RealLmoFrameAcceptsTheCanGroundTruth's concern)
    EXPECT_TRUE(lines.at(can).at("verdict") == "accepted" || lines.at(can).at("verdict") == "rejected");
    EXPECT_TRUE(lines.at(can).at("evidence").at("rendered_px").get<int>() > 1000);
    if (im == 3) {
      EXPECT_EQ(lines.at(3).at("verdict"), "error");
      EXPECT_THAT(lines.at(3).at("detail").get<std::string>(), HasSubstr("unknown obj_id 7"));
    }
    EXPECT_TRUE(fs::exists(dir / "out" / ("000002_00000" + std::to_string(im) + "_overlay.png")));
  }
  for (int im : {4, 5}) {
    SCOPED_TRACE("image " + std::to_string(im));
    EXPECT_EQ(images[im].at("status"), "skipped");
    EXPECT_FALSE(images[im].at("error").get<std::string>().empty());
    EXPECT_EQ(images[im].at("hypotheses")[0].at("verdict"), "error");
    EXPECT_FALSE(fs::exists(dir / "out" / ("000002_00000" + std::to_string(im) + "_overlay.png")));
  }
  // results.csv: the accepted ones of the verified images, and nothing else.
  std::set<int> accepted_lines, result_lines;
  for (int im : {3, 6})
    for (const auto& [line, h] : by_line(images[im]))
      if (h.at("accepted").get<bool>()) accepted_lines.insert(line);
  auto results = hvs::read_bop_results((dir / "out" / "results.csv").string());
  ASSERT_TRUE(results.ok());
  const auto input = hvs::read_bop_results(csv);
  ASSERT_TRUE(input.ok());
  for (const auto& row : results->rows) {
    EXPECT_TRUE(row.im_id == 3 || row.im_id == 6);
    for (const auto& in : input->rows)
      if (in.im_id == row.im_id && in.hypothesis.model_id == row.hypothesis.model_id &&
          (in.hypothesis.T_cam_model.t - row.hypothesis.T_cam_model.t).norm() < 1e-6)
        result_lines.insert(in.line);
  }
  EXPECT_EQ(result_lines, accepted_lines);
  EXPECT_EQ(results->rows.size(), accepted_lines.size());
  fs::remove_all(dir);
}

TEST(CliVerify, NothingVerifiableIsExitCode2) {
  const fs::path dir = temp_dir("nothing");
  const fs::path root = make_broken_lmo(dir);
  const std::string rest = can_row_rest();
  std::ofstream(dir / "h.csv") << "scene_id,im_id,obj_id,score,R,t,time\n"
                               << "2,4,5," << rest << "\n"
                               << "2,5,5," << rest << "\n"
                               << "2,6,9," << rest << "\n";
  const CliRun r = run("verify --dataset " + root.string() + " --hypotheses " + (dir / "h.csv").string() + " --out " +
                       (dir / "r.csv").string() + " --report " + (dir / "r.json").string() + " --backend cpu");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("line 4: unknown obj_id 9"));
  EXPECT_EQ(read_json(dir / "r.json").at("summary").at("images_verified"), 0);
  fs::remove_all(dir);
}

class CliVerifyLmo : public ::testing::TestWithParam<const char*> {};

TEST_P(CliVerifyLmo, RealLmoFrameAcceptsTheCanGroundTruth) {
  const fs::path dir = temp_dir(std::string("lmo_") + GetParam());
  const std::string gt = kLmo + "/test/000002/gt_rows_from_bop_toolkit_im3.csv";
  const CliRun r = run("verify --dataset " + kLmo + " --hypotheses " + gt + " --out " + (dir / "r.csv").string() +
                       " --report " + (dir / "r.json").string() + " --overlays " + dir.string() + " --backend " +
                       GetParam() + " --no-progress");
  EXPECT_EQ(r.code, 1) << r.output;  // the 7 rows of objects without a mesh are skipped
  for (int obj : {1, 6, 8, 9, 10, 11, 12}) EXPECT_THAT(r.output, HasSubstr("unknown obj_id " + std::to_string(obj)));
  EXPECT_THAT(r.output, HasSubstr("obj_000001.{ply,glb,gltf}"));
  auto results = hvs::read_bop_results((dir / "r.csv").string());
  ASSERT_TRUE(results.ok());
  ASSERT_EQ(results->rows.size(), 1u) << r.output;
  EXPECT_EQ(results->rows[0].hypothesis.model_id, 5);
  EXPECT_EQ(results->rows[0].line, 2);
  const json rep = read_json(dir / "r.json");
  const auto lines = by_line(rep.at("images")[0]);
  EXPECT_EQ(lines.size(), 8u);
  EXPECT_EQ(lines.at(3).at("verdict"), "accepted") << lines.at(3).dump(1);  // obj 5 is on line 3 of the file
  EXPECT_EQ(rep.at("errors").size(), 7u);
  cv::Mat overlay = cv::imread((dir / "000002_000003_overlay.png").string());
  EXPECT_EQ(overlay.cols, 640);
  EXPECT_EQ(overlay.rows, 480);
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Backends, CliVerifyLmo, ::testing::Values("cpu", "gpu"),
                         [](const ::testing::TestParamInfo<const char*>& i) { return std::string(i.param); });

/// A copy of the demo's JSON files (models linked) in a temporary folder, for `hvs synth` to fill.
fs::path demo_without_images(const fs::path& dir) {
  const fs::path root = dir / "demo", scene = root / "test" / "000001";
  fs::create_directories(scene);
  fs::create_directories(root / "models");
  for (const auto& e : fs::directory_iterator(kDemo + "/models"))
    fs::create_symlink(fs::canonical(e.path()), root / "models" / e.path().filename());
  fs::copy_file(kDemo + "/camera.json", root / "camera.json");
  for (const char* f : {"scene_camera.json", "scene_gt.json"}) fs::copy_file(kDemo + "/test/000001/" + f, scene / f);
  return root;
}

TEST(CliSynth, ReproducesTheCommittedDemoFrame) {
  const fs::path dir = temp_dir("synth");
  const fs::path root = demo_without_images(dir);
  const CliRun r = run("synth --dataset " + root.string() + " --table");
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string made = (root / "test" / "000001").string(), kept = kDemo + "/test/000001";
  cv::Mat d0 = cv::imread(kept + "/depth/000001.png", cv::IMREAD_ANYDEPTH);
  cv::Mat d1 = cv::imread(made + "/depth/000001.png", cv::IMREAD_ANYDEPTH);
  cv::Mat c0 = cv::imread(kept + "/rgb/000001.png", cv::IMREAD_COLOR);
  cv::Mat c1 = cv::imread(made + "/rgb/000001.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(d0.empty());
  ASSERT_FALSE(d1.empty());
  ASSERT_EQ(d1.type(), CV_16UC1);
  ASSERT_EQ(d0.size(), d1.size());
  ASSERT_EQ(c0.size(), c1.size());
  EXPECT_EQ(d1.cols, 640);
  EXPECT_EQ(d1.rows, 480);
  // Same renderer, same seed: the same frame (a few edge pixels may move if the renderer's rules change).
  EXPECT_LT(cv::countNonZero(d0 != d1), 0.002 * d0.total()) << "assets/demo is stale: rerun hvs synth";
  cv::Mat diff;
  cv::absdiff(c0, c1, diff);
  EXPECT_LT(cv::mean(diff)[0], 0.5) << "assets/demo is stale: rerun hvs synth";

  // Kinect-like: a few percent of pixels without depth, millimetre steps, noise of a few mm on the table.
  const double holes = 1.0 - cv::countNonZero(d1) / static_cast<double>(d1.total());
  EXPECT_GT(holes, 0.003);
  EXPECT_LT(holes, 0.08);
  fs::remove_all(dir);
}

TEST(CliSynth, CleanFrameMatchesTheRenderedGroundTruth) {
  const fs::path dir = temp_dir("synth_clean");
  const fs::path root = demo_without_images(dir);
  CliRun r = run("synth --dataset " + root.string() + " --table --clean");
  ASSERT_EQ(r.code, 0) << r.output;
  // The true rows as a hypotheses file: the noise-free frame must agree with their rendering to the mm step.
  auto hyps = hvs::read_bop_results(kDemo + "/hypotheses.csv");
  ASSERT_TRUE(hyps.ok());
  std::vector<hvs::BopResultRow> truth;
  for (const auto& row : hyps->rows)
    if (kDemoTrueLines.count(row.line)) truth.push_back(row);
  ASSERT_TRUE(hvs::write_bop_results((dir / "gt.csv").string(), truth).ok());
  r = run("render --dataset " + root.string() + " --hypotheses " + (dir / "gt.csv").string() + " --out " +
          (dir / "ren").string() + " --renderer cpu --no-progress");
  ASSERT_EQ(r.code, 0) << r.output;
  cv::Mat ren = cv::imread((dir / "ren" / "000001_000001_depth.png").string(), cv::IMREAD_ANYDEPTH);
  cv::Mat obs = cv::imread((root / "test" / "000001" / "depth" / "000001.png").string(), cv::IMREAD_ANYDEPTH);
  ASSERT_EQ(ren.size(), obs.size());
  long objects = 0, equal = 0;
  for (int v = 0; v < ren.rows; ++v)
    for (int u = 0; u < ren.cols; ++u) {
      const int a = ren.at<uint16_t>(v, u), b = obs.at<uint16_t>(v, u);
      if (a == 0) continue;
      ++objects;
      equal += std::abs(a - b) <= 1;
    }
  EXPECT_GT(objects, 20000);
  EXPECT_GT(static_cast<double>(equal) / objects, 0.99);  // the table is behind, never in front of an object
  fs::remove_all(dir);
}

TEST(CliSynth, TableNeedsTheCameraPose) {
  const fs::path dir = temp_dir("synth_pose");
  const fs::path root = demo_without_images(dir);
  std::ofstream(root / "test" / "000001" / "scene_camera.json")
      << R"({"1": {"cam_K": [580, 0, 319.5, 0, 580, 239.5, 0, 0, 1], "depth_scale": 1.0}})";
  const CliRun r = run("synth --dataset " + root.string() + " --table");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("cam_R_w2c"));
  fs::remove_all(dir);
}

}  // namespace
