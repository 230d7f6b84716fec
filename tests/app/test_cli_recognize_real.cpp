// `hvs recognize` end to end on real captures (../shared/data, read only), without any hypothesis and without the
// ground truth: the PCL milk scene (Kinect), the LM-O sample with the can as the only model, and the two YCB-Video
// frames with their seven models; and the target shape, five objects apart on a table against eight
// models, synthesised from the YCB-Video models (bench/make_recognize_scene.py, hvs synth). Each row of results.csv is compared with scene_gt.json by obj_id and
// translation (the YCB boxes and the mug are compared by position only: a box fits as well turned half round,
// and the verification, not this test, decides between such twins by colour and sites).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>

#include "core/bop.hpp"
#include "tests/support/cli.hpp"

namespace fs = std::filesystem;
using namespace hvs;

namespace {

const std::string kData = HVS_SHARED_DATA;

struct Outcome {
  int rows = 0;
  int matched = 0;     ///< rows within max_dt of a ground-truth object with the same obj_id
  int invented = 0;    ///< rows with no such object
  std::map<std::pair<int, int>, int> found;  ///< (im_id, obj_id) -> rows matching it
  std::map<int, int> rows_of;                ///< im_id -> rows
  std::string detail;
};

/// Runs recognize on `dataset` (extra arguments `args`) and compares its rows with every scene's scene_gt.json.
Outcome recognize(const std::string& dataset, const std::string& args, const char* name, double max_dt,
                  double max_deg = 1e9) {
  Outcome o;
  const fs::path dir = test::temp_dir(name);
  const auto t0 = std::chrono::steady_clock::now();
  const test::CliRun r = test::run_cli("recognize --dataset " + dataset + " --out " + (dir / "r.csv").string() +
                                       " --report " + (dir / "r.json").string() + " --backend cpu --no-progress " + args);
  std::printf("%s: %.1f s\n%s", name, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
              r.output.c_str());
  EXPECT_EQ(r.code, 0) << r.output;
  auto rows = read_bop_results((dir / "r.csv").string());
  EXPECT_TRUE(rows.ok()) << rows.message();
  if (!rows) return o;
  auto ds = open_bop_dataset(dataset);
  EXPECT_TRUE(ds.ok());
  o.rows = static_cast<int>(rows->rows.size());
  for (const BopResultRow& row : rows->rows) {
    ++o.rows_of[row.im_id];
    auto gt = read_scene_gt(ds->scene_dir(row.scene_id) + "/scene_gt.json");
    EXPECT_TRUE(gt.ok()) << gt.message();
    bool ok = false;
    char buf[200];
    for (const BopGtEntry& g : gt->at(row.im_id)) {
      if (g.obj_id != row.hypothesis.model_id) continue;
      const double dt = (row.hypothesis.T_cam_model.t - g.T_cam_model.t).norm();
      const double deg = Eigen::AngleAxisd(row.hypothesis.T_cam_model.R.transpose() * g.T_cam_model.R).angle() * 180 / M_PI;
      std::snprintf(buf, sizeof buf, "image %d obj %d: %.1f mm, %.1f deg\n", row.im_id, g.obj_id, 1e3 * dt, deg);
      o.detail += buf;
      if (dt < max_dt && deg < max_deg) ok = true;
    }
    if (ok) ++o.matched, ++o.found[{row.im_id, row.hypothesis.model_id}];
    else ++o.invented, o.detail += "image " + std::to_string(row.im_id) + " obj " + std::to_string(row.hypothesis.model_id) + ": not there\n";
  }
  std::printf("%s", o.detail.c_str());
  fs::remove_all(dir);
  return o;
}

}  // namespace

TEST(CliRecognizeReal, FindsTheMilkCartonInThePclScene) {
  const Outcome o = recognize(kData + "/pcl_milk_bop", "", "recognize_milk", 0.005, 2.0);
  EXPECT_EQ(o.rows, 1) << o.detail;
  EXPECT_EQ(o.matched, 1) << o.detail;
}

TEST(CliRecognizeReal, FindsTheLmoCanAndNothingElseAmongSevenOtherObjects) {
  // The sample's models/ holds the can (obj 5) only; the frame shows seven more annotated objects.
  const Outcome o = recognize(kData + "/bop_lmo_sample", "", "recognize_lmo", 0.010, 5.0);
  EXPECT_EQ(o.rows, 1) << o.detail;
  EXPECT_EQ(o.matched, 1) << o.detail;
  EXPECT_EQ((o.found.count({3, 5})), 1u) << o.detail;
}

TEST(CliRecognizeReal, YcbVideoFindsTheAnnotatedObjects) {
  const Outcome o = recognize(kData + "/ycbv_sample", "", "recognize_ycbv", 0.010);
  // Frame 1 (gelatin box, mug, foam brick, apart on the table): all three, nothing else.
  for (int obj : {8, 14, 21}) EXPECT_EQ((o.found.count({1, obj})), 1u) << "obj " << obj << "\n" << o.detail;
  EXPECT_EQ(o.rows_of.count(1) ? o.rows_of.at(1) : 0, 3) << o.detail;
  // Frame 2: the four objects touch, so the support-plane clusters make one segment of them. The pitcher is
  // found in it, then (explaining away) the sugar box, the master chef can and the potted meat can in what the
  // pitcher leaves. A gelatin box fits the front of the potted meat can; it loses in the scene search because
  // it leaves the rest of the can's points unexplained beside it (the clutter term, on with a support plane).
  for (int obj : {1, 3, 9, 11}) EXPECT_EQ((o.found.count({2, obj})), 1u) << "obj " << obj << "\n" << o.detail;
  EXPECT_EQ(o.rows_of.count(2) ? o.rows_of.at(2) : 0, 4) << o.detail;
  EXPECT_EQ(o.invented, 0) << o.detail;
  EXPECT_EQ(o.rows, o.matched + o.invented);
}

TEST(CliRecognizeReal, FiveObjectsAgainstEightModelsOnASyntheticTable) {
  // The scene of bench/recognize_scene.sh: master chef can, sugar box, gelatin box, mug and foam brick apart on
  // a table; the potted meat can, the pitcher and the label box are models without an instance.
  const fs::path dir = test::temp_dir("recognize_target");
  const test::CliRun made = test::run_command("python3 " + std::string(HVS_SOURCE_DIR) +
                                              "/bench/make_recognize_scene.py " + dir.string() + " --shared " +
                                              kData + "/..");
  ASSERT_EQ(made.code, 0) << made.output;
  const test::CliRun synth = test::run_cli("synth --dataset " + dir.string() + " --table");
  ASSERT_EQ(synth.code, 0) << synth.output;
  // Position only: the mug's handle is out of view and the foam brick's 52.6 x 51.2 mm cross-section lets it
  // turn a quarter (11.8 mm between the origins); the cans and boxes come within 1 mm and 3 degrees.
  const Outcome o = recognize(dir.string(), "", "recognize_target_run", 0.015);
  for (int obj : {1, 3, 8, 14, 21}) EXPECT_EQ((o.found.count({1, obj})), 1u) << "obj " << obj << "\n" << o.detail;
  EXPECT_EQ(o.rows, 5) << o.detail;
  EXPECT_EQ(o.invented, 0) << o.detail;
  fs::remove_all(dir);
}
