// `hvs verify --cascade on` (the default) accepts exactly the rows of `--cascade off` (verify/cascade.hpp), on every
// dataset of ../shared/data with hypotheses and on the demo, per hypothesis (--search none) and with the default
// scene search. Where a dataset has ground truth but no hypotheses file (LM-O, YCB-V, the PCL milk carton), the
// hypotheses are its ground truth plus poses within 30 degrees / 15 mm of it, as a pose estimator gives them.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "core/bop.hpp"
#include "tests/support/cli.hpp"

namespace {

using hvs::test::rows_without_time;
using hvs::test::run_cli;
using hvs::test::temp_dir;
using nlohmann::json;
namespace fs = std::filesystem;

const std::string kData = HVS_SHARED_DATA;
const std::string kDemo = std::string(HVS_SOURCE_DIR) + "/assets/demo";

/// The ground truth of every image, and `per_object` poses within 30 degrees / 15 mm of each instance.
fs::path perturbed_ground_truth(const std::string& root, int per_object, const fs::path& dir) {
  auto ds = hvs::open_bop_dataset(root);
  EXPECT_TRUE(ds) << ds.message();
  std::vector<hvs::BopResultRow> rows;
  std::mt19937 rng(19);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u(0, 1);
  for (int scene : ds->scene_ids()) {
    auto gt = hvs::read_scene_gt(ds->scene_dir(scene) + "/scene_gt.json");
    if (!gt) continue;
    for (const auto& [im, entries] : *gt)
      for (const hvs::BopGtEntry& e : entries) {
        if (!fs::exists(ds->model_path(e.obj_id))) continue;  // LM-O's sample has the can's model only
        for (int k = 0; k <= per_object; ++k) {
          hvs::BopResultRow r;
          r.scene_id = scene, r.im_id = im;
          r.hypothesis = {e.obj_id, e.T_cam_model, 1.0};
          if (k > 0) {
            const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
            r.hypothesis.T_cam_model.R = Eigen::AngleAxisd(30 * M_PI / 180 * u(rng), axis).toRotationMatrix() *
                                         e.T_cam_model.R;
            Eigen::Vector3d d;
            do d = Eigen::Vector3d(2 * u(rng) - 1, 2 * u(rng) - 1, 2 * u(rng) - 1);
            while (d.squaredNorm() > 1);
            r.hypothesis.T_cam_model.t += 0.015 * d;
          }
          rows.push_back(r);
        }
      }
  }
  const fs::path csv = dir / "hypotheses.csv";
  EXPECT_TRUE(hvs::write_bop_results(csv.string(), rows));
  return csv;
}

/// Hypotheses the cascade rejected at a coarse level, from a report.json.
int coarse_rejections(const fs::path& report) {
  std::ifstream in(report);
  const json j = json::parse(in);
  int n = 0;
  for (const json& im : j.at("images"))
    for (const json& h : im.at("hypotheses")) n += h.value("coarse_stride", 0) > 0;
  return n;
}

/// Runs `hvs verify` with the cascade on and off, with and without the scene search: the same accepted rows.
/// Returns the number of coarse rejections with the scene search (so that a test can require the cascade to work).
int expect_same_rows(const std::string& dataset, const fs::path& hyps, const fs::path& dir,
                     const std::string& backend = "cpu", const std::string& extra_args = "") {
  int coarse = 0;
  for (const std::string search : {"none", "exhaustive"}) {
    std::vector<std::string> rows[2];
    for (int on = 0; on < 2; ++on) {
      const fs::path out = dir / (search + (on ? "_on" : "_off") + ".csv");
      const fs::path report = dir / (search + (on ? "_on" : "_off") + ".json");
      const auto r = run_cli("verify --dataset " + dataset + " --hypotheses " + hyps.string() + " --out " +
                             out.string() + " --report " + report.string() + " --search " + search + " --backend " +
                             backend + " --cascade " + (on ? "on" : "off") + " --no-progress" + extra_args);
      EXPECT_EQ(r.code, 0) << r.output;
      rows[on] = rows_without_time(out);
      if (on && search == "exhaustive") coarse = coarse_rejections(report);
      if (!on) {
        EXPECT_EQ(coarse_rejections(report), 0) << "--cascade off rejected coarsely";
      }
    }
    EXPECT_GT(rows[0].size(), 1u) << search << ": nothing accepted";
    if (backend == "cpu") {
      EXPECT_EQ(rows[1], rows[0]) << search;
      continue;
    }
    // Vulkan: the same rows; the score within 1e-5. The raster may give a pixel's colour one 8-bit hue step more
    // or less depending on where the tile sits in the batch's atlas, so any change of the batch (the cascade's, or
    // a request with one decoy less) moves a score by about 1e-6.
    EXPECT_EQ(rows[1].size(), rows[0].size()) << search;
    for (size_t k = 1; k < rows[0].size() && k < rows[1].size(); ++k) {
      const auto fields = [](const std::string& row) {
        std::vector<std::string> f;
        std::stringstream in(row);
        for (std::string x; std::getline(in, x, ',');) f.push_back(x);
        return f;
      };
      auto a = fields(rows[0][k]), b = fields(rows[1][k]);
      EXPECT_EQ(a.size(), b.size()) << rows[0][k];
      if (a.size() != b.size() || a.size() < 4) continue;
      EXPECT_NEAR(std::stod(b[3]), std::stod(a[3]), 1e-5) << rows[0][k];
      a[3] = b[3] = "";
      EXPECT_EQ(b, a) << search;
    }
  }
  return coarse;
}

TEST(CliCascade, DemoSameRowsOnTheCpuAndOnVulkan) {
  const auto dir = temp_dir("cascade_demo");
  expect_same_rows(kDemo, fs::path(kDemo) / "hypotheses.csv", dir, "cpu");
  expect_same_rows(kDemo, fs::path(kDemo) / "hypotheses.csv", dir, "gpu");
  // On lavapipe the default scores the coarse levels on the CPU reference; every level on the device too.
  const fs::path settings = dir / "coarse_on_device.json";
  std::ofstream(settings) << R"({"verify": {"cascade": {"coarse_backend": "device"}}})";
  EXPECT_GT(expect_same_rows(kDemo, fs::path(kDemo) / "hypotheses.csv", dir, "gpu", " --params " + settings.string()),
            0);
}

TEST(CliCascade, HvSyntheticDevSameRows) {
  const auto dir = temp_dir("cascade_synthetic");
  const std::string data = kData + "/hv_synthetic_dev";
  expect_same_rows(data + "/dataset", data + "/hypotheses.csv", dir);
}

TEST(CliCascade, LmoSameRowsAndMostWrongPosesRejectedCoarsely) {
  const auto dir = temp_dir("cascade_lmo");
  const std::string data = kData + "/bop_lmo_sample";
  const int coarse = expect_same_rows(data, perturbed_ground_truth(data, 60, dir), dir);
  EXPECT_GT(coarse, 30) << "of 61 hypotheses";
}

TEST(CliCascade, YcbvSameRows) {
  const auto dir = temp_dir("cascade_ycbv");
  const std::string data = kData + "/ycbv_sample";
  EXPECT_GT(expect_same_rows(data, perturbed_ground_truth(data, 12, dir), dir), 0);
}

TEST(CliCascade, PclMilkSameRows) {
  const auto dir = temp_dir("cascade_milk");
  const std::string data = kData + "/pcl_milk_bop";
  EXPECT_GT(expect_same_rows(data, perturbed_ground_truth(data, 40, dir), dir), 0);
}

}  // namespace
