// The targets of issue 18 on the labelled benchmark ../shared/data/hv_synthetic_dev, measured by
// bench/hv_synthetic.sh as bench/README.md records them: `hvs verify` over its 304 hypotheses (F1 >= 0.97,
// precision >= 0.99, no correct hypothesis rejected for colliding with another correct one) and `hvs recognize`
// on its 16 scenes with their before frames (recall >= 0.90, precision >= 0.95, every model found in at least 7
// of 10 of its instances). The scoring is bench/eval_hv_synthetic.cpp (BOP MSSD < 0.1 x diameter over the
// models' symmetries). The time per image is a benchmark's business, not this test's.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <regex>
#include <string>

#include "tests/support/cli.hpp"

namespace {

/// One run of the benchmark for both checks (ctest runs each test in a process of its own: one test).
std::string run_benchmark() {
  const std::filesystem::path dir = hvs::test::temp_dir("hv_synthetic");
  const hvs::test::CliRun r = hvs::test::run_command(
      "HVS=" + std::string(HVS_CLI) + " EVAL=" + std::string(HVS_EVAL) + " HVS_SHARED_DATA=" HVS_SHARED_DATA " bash " +
      std::string(HVS_SOURCE_DIR) + "/bench/hv_synthetic.sh " + dir.string() + " cpu");
  EXPECT_EQ(r.code, 0) << r.output;
  std::printf("%s", r.output.c_str());
  std::filesystem::remove_all(dir);
  return r.output;
}

double number_after(const std::string& text, const std::string& what) {
  std::smatch m;
  if (!std::regex_search(text, m, std::regex(what + " ([0-9.]+)"))) return -1;
  return std::stod(m[1]);
}

}  // namespace

TEST(HvSyntheticDev, VerifyAndRecognizeMeetTheTargets) {
  const std::string out = run_benchmark();
  // Verify accepts the correct hypotheses and no wrong one.
  const std::string verify = out.substr(0, out.find("hvs recognize"));
  EXPECT_GE(number_after(verify, "F1"), 0.97) << verify;
  EXPECT_GE(number_after(verify, "precision"), 0.99) << verify;
  EXPECT_EQ(verify.find("collision (with a correct one)"), std::string::npos) << verify;
  // Recognize finds nine in ten objects, every model seven in ten of its instances, and invents few.
  const size_t at = out.find("hvs recognize");
  ASSERT_NE(at, std::string::npos) << out;
  const std::string rec = out.substr(at);
  EXPECT_GE(number_after(rec, "recall"), 0.90) << rec;
  EXPECT_GE(number_after(rec, "precision"), 0.95) << rec;
  const std::regex per_model("obj ([0-9]+) ([0-9]+)/([0-9]+)");
  const std::string line = rec.substr(rec.find("per model"), rec.find('\n', rec.find("per model")) - rec.find("per model"));
  int models = 0;
  for (auto it = std::sregex_iterator(line.begin(), line.end(), per_model); it != std::sregex_iterator(); ++it) {
    ++models;
    const int found = std::stoi((*it)[2]), instances = std::stoi((*it)[3]);
    EXPECT_GE(10 * found, 7 * instances) << "obj " << (*it)[1] << ": " << found << " of " << instances;
  }
  EXPECT_EQ(models, 8) << line;
}
