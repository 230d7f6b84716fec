// `hvs render` end to end: the real LM-O frame with good and bad rows, and the bundled demo on both renderers.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "tests/support/cli.hpp"

namespace fs = std::filesystem;
using namespace hvs;
using ::testing::HasSubstr;

namespace {

using test::CliRun;

CliRun run(const std::string& args) { return test::run_cli(args); }

fs::path temp_dir(const std::string& name) { return test::temp_dir("" + name); }

const std::string kLmo = std::string(HVS_SHARED_DATA) + "/bop_lmo_sample";

TEST(CliRender, RendersTheRealLmoFrameAndReportsBadRowsByLine) {
  const fs::path dir = temp_dir("render");
  // Line 2: the can's ground-truth row (from the bop_toolkit GT file); 3: unknown obj_id; 4: 6 fields;
  // 5: an image that has no camera entry.
  std::ifstream gt(kLmo + "/test/000002/gt_rows_from_bop_toolkit_im3.csv");
  std::string line, can_row;
  while (std::getline(gt, line))
    if (line.rfind("2,3,5,", 0) == 0) can_row = line;
  ASSERT_FALSE(can_row.empty());
  const std::string rest = can_row.substr(std::string("2,3,5,").size());
  std::ofstream(dir / "h.csv") << "scene_id,im_id,obj_id,score,R,t,time\n"
                               << can_row << "\n"
                               << "2,3,7," << rest << "\n"
                               << "2,3,5,1.0,1 0 0 0 1 0 0 0 1,0 0 500\n"
                               << "2,99,5," << rest << "\n";
  const CliRun r = run("render --dataset " + kLmo + " --hypotheses " + (dir / "h.csv").string() + " --out " +
                    (dir / "out").string() + " --no-progress");
  EXPECT_EQ(r.code, 1) << r.output;  // some rows skipped, the rest rendered
  EXPECT_THAT(r.output, HasSubstr("line 3: unknown obj_id 7"));
  EXPECT_THAT(r.output, HasSubstr(":4: expected 7 comma-separated fields"));
  EXPECT_THAT(r.output, HasSubstr("scene 2 image 99"));

  cv::Mat depth = cv::imread((dir / "out" / "000002_000003_depth.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(depth.empty()) << r.output;
  ASSERT_EQ(depth.type(), CV_16UC1);
  cv::Mat observed = cv::imread(kLmo + "/test/000002/depth/000003.png", cv::IMREAD_UNCHANGED);
  std::vector<int> err;
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      const int d = depth.at<uint16_t>(v, u), o = observed.at<uint16_t>(v, u);
      if (d > 0 && o > 0) err.push_back(std::abs(d - o));
    }
  ASSERT_GT(err.size(), 2000u);
  std::nth_element(err.begin(), err.begin() + err.size() / 2, err.end());
  EXPECT_LT(err[err.size() / 2], 10) << "median |rendered - observed| [mm]";
  EXPECT_TRUE(fs::exists(dir / "out" / "000002_000003_color.png"));
  EXPECT_TRUE(fs::exists(dir / "out" / "000002_000003_depth_vis.png"));
  EXPECT_FALSE(fs::exists(dir / "out" / "000002_000099_depth.png"));
  fs::remove_all(dir);
}

TEST(CliRender, FailsClearlyOnMissingInputs) {
  const fs::path dir = temp_dir("missing");
  CliRun r = run("render --dataset " + (dir / "nope").string() + " --hypotheses x.csv --out " + dir.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.output, HasSubstr((dir / "nope").string()));
  r = run("render --dataset " + kLmo + " --hypotheses " + (dir / "none.csv").string() + " --out " + dir.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.output, HasSubstr("none.csv"));
  fs::remove_all(dir);
}

TEST(CliRender, DemoRendersTheSameOnVulkanAndOnTheCpuReference) {
  const fs::path dir = temp_dir("demo");
  const std::string demo = std::string(HVS_SOURCE_DIR) + "/assets/demo";
  for (const char* r : {"gpu", "cpu"}) {
    const CliRun out = run("render --dataset " + demo + " --hypotheses " + demo + "/hypotheses.csv --out " +
                        (dir / r).string() + " --renderer " + r + " --no-progress");
    ASSERT_EQ(out.code, 0) << out.output;
  }
  cv::Mat g = cv::imread((dir / "gpu" / "000001_000001_depth.png").string(), cv::IMREAD_UNCHANGED);
  cv::Mat c = cv::imread((dir / "cpu" / "000001_000001_depth.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(g.empty());
  ASSERT_EQ(g.size(), c.size());
  long both = 0, close = 0, fg = 0;
  for (int v = 0; v < g.rows; ++v)
    for (int u = 0; u < g.cols; ++u) {
      const int a = g.at<uint16_t>(v, u), b = c.at<uint16_t>(v, u);
      if (a > 0) ++fg;
      if (a > 0 && b > 0) {
        ++both;
        if (std::abs(a - b) <= 1) ++close;
      }
    }
  EXPECT_GT(fg, 20000);  // four objects in view
  EXPECT_GE(static_cast<double>(close) / both, 0.995);
  fs::remove_all(dir);
}

}  // namespace
