// Settings a user can reach, from the command line: `hvs params` prints the defaults, `--params` on verify,
// recognize and serve reads them (the same rows as without; a changed threshold changes the verdicts; a bad
// value is refused at start, naming the field), and `hvs --version`.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "tests/support/cli.hpp"

namespace hvs::test {
namespace {

using ::testing::HasSubstr;
using nlohmann::json;
namespace fs = std::filesystem;

const std::string kDemo = std::string(HVS_SOURCE_DIR) + "/assets/demo";

std::string read_all(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// scene_id,...,t of each row (no time).
std::string rows(const fs::path& csv) {
  std::istringstream in(read_all(csv));
  std::string out;
  for (std::string l; std::getline(in, l);) out += l.substr(0, l.rfind(',')) + "\n";
  return out;
}

TEST(CliParams, DefaultsGiveTheSameRowsAndAChangedThresholdChangesTheVerdicts) {
  const fs::path dir = temp_dir("cli_params");
  const CliRun p = run_cli("params");
  ASSERT_EQ(p.code, 0) << p.output;
  const json defaults = json::parse(p.output);
  EXPECT_EQ(defaults["verify"]["min_inlier_fraction"], 0.75);
  std::ofstream(dir / "p.json") << p.output;
  const std::string base = "verify --dataset " + kDemo + " --hypotheses " + kDemo + "/hypotheses.csv --backend cpu " +
                           "--no-progress --out ";
  CliRun plain = run_cli(base + (dir / "plain.csv").string());
  CliRun with = run_cli(base + (dir / "with.csv").string() + " --params " + (dir / "p.json").string() + " --report " +
                        (dir / "report.json").string());
  ASSERT_EQ(plain.code, 0) << plain.output;
  ASSERT_EQ(with.code, 0) << with.output;
  EXPECT_EQ(rows(dir / "plain.csv"), rows(dir / "with.csv"));
  // The effective settings are in the report.
  const json report = json::parse(read_all(dir / "report.json"));
  EXPECT_EQ(report["settings"]["verify"], defaults["verify"]);
  // min_inlier_fraction 0.99: every hypothesis needs 99 % inliers among its visible pixels, which no real pose of
  // the noisy demo frame has: the true poses are rejected as too_few_inliers.
  json strict = defaults;
  strict["verify"]["min_inlier_fraction"] = 0.99;
  std::ofstream(dir / "strict.json") << strict.dump(2);
  CliRun s = run_cli(base + (dir / "strict.csv").string() + " --params " + (dir / "strict.json").string() +
                     " --search none --report " + (dir / "strict_report.json").string());
  EXPECT_EQ(s.code, 0) << s.output;
  EXPECT_THAT(s.output, HasSubstr("too_few_inliers"));
  std::istringstream csv(read_all(dir / "strict.csv"));
  int accepted = -1;
  for (std::string l; std::getline(csv, l);) ++accepted;
  EXPECT_LT(accepted, 4) << read_all(dir / "strict.csv");
  const json sr = json::parse(read_all(dir / "strict_report.json"));
  EXPECT_EQ(sr["settings"]["verify"]["min_inlier_fraction"], 0.99);
  // A flag given on the command line goes over the file.
  CliRun over = run_cli(base + (dir / "over.csv").string() + " --params " + (dir / "strict.json").string() +
                        " --search none --pixel-stride 2 --report " + (dir / "over.json").string());
  EXPECT_EQ(over.code, 0) << over.output;
  EXPECT_EQ(json::parse(read_all(dir / "over.json"))["settings"]["verify"]["pixel_stride"], 2);
  fs::remove_all(dir);
}

TEST(CliParams, BadValuesAreRefusedAtStartNamingTheField) {
  const fs::path dir = temp_dir("cli_params_bad");
  std::ofstream(dir / "typo.json") << R"({"verify": {"min_inlier_fractoin": 0.9}})";
  std::ofstream(dir / "range.json") << R"({"recognize": {"cluster": {"tolerance_m": -0.01}}})";
  std::ofstream(dir / "broken.json") << R"({"verify": )";
  struct Case {
    std::string file, message;
  };
  const Case cases[] = {{"typo.json", "verify.min_inlier_fractoin: unknown field"},
                        {"range.json", "recognize: cluster: "},
                        {"broken.json", "not valid JSON"}};
  for (const Case& c : cases) {
    const std::string f = (dir / c.file).string();
    CliRun v = run_cli("verify --dataset " + kDemo + " --hypotheses " + kDemo + "/hypotheses.csv --backend cpu " +
                       "--no-progress --out " + (dir / "v.csv").string() + " --params " + f);
    EXPECT_EQ(v.code, 2) << v.output;
    EXPECT_THAT(v.output, HasSubstr("--params " + f + ": " + c.message)) << v.output;
    CliRun r = run_cli("recognize --dataset " + kDemo + " --backend cpu --no-progress --out " +
                       (dir / "r.csv").string() + " --params " + f);
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_THAT(r.output, HasSubstr(c.message)) << r.output;
    CliRun s = run_cli("serve --models " + kDemo + "/models --backend cpu --listen 127.0.0.1:0 --params " + f);
    EXPECT_EQ(s.code, 2) << s.output;
    EXPECT_THAT(s.output, HasSubstr(c.message)) << s.output;
  }
  // A file that does not exist is refused by the option itself.
  CliRun missing = run_cli("verify --dataset " + kDemo + " --hypotheses x.csv --out y.csv --params /nonexistent.json");
  EXPECT_NE(missing.code, 0);
  fs::remove_all(dir);
}

TEST(CliParams, RecognizeReadsItsSettings) {
  const fs::path dir = temp_dir("cli_params_recognize");
  json doc = json::parse(run_cli("params").output);
  doc["recognize"]["explain_rounds"] = 0;
  std::ofstream(dir / "p.json") << doc.dump();
  CliRun r = run_cli("recognize --dataset " + kDemo + " --backend cpu --no-progress --out " + (dir / "r.csv").string() +
                     " --report " + (dir / "r.json").string() + " --params " + (dir / "p.json").string());
  EXPECT_EQ(r.code, 0) << r.output;
  const json report = json::parse(read_all(dir / "r.json"));
  EXPECT_EQ(report["settings"]["recognize"]["explain_rounds"], 0);
  EXPECT_EQ(report["recognize_params"]["explain_rounds"], 0);
  fs::remove_all(dir);
}

TEST(CliVersion, PrintsTheVersionAndCommit) {
  CliRun v = run_cli("--version");
  EXPECT_EQ(v.code, 0);
  EXPECT_THAT(v.output, HasSubstr("hvs 0.1.0 (commit "));
}

}  // namespace
}  // namespace hvs::test
