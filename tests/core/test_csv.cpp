// BOP19 results CSV: bop_toolkit's real rows, a write/read round trip, and per-row errors.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

#include "core/bop.hpp"
#include "test_util.hpp"

namespace hvs {
namespace {
using test::data;
using ::testing::HasSubstr;

const std::string kRows = "bop_lmo_sample/test/000002/gt_rows_from_bop_toolkit_im3.csv";

TEST(CoreCsv, ReadsTheBopToolkitRows) {
  Result<BopResults> r = read_bop_results(data(kRows));
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_TRUE(r->errors.empty()) << r->errors[0].message;
  ASSERT_EQ(r->rows.size(), 8u);
  const BopResultRow& a = r->rows[0];
  EXPECT_EQ(a.scene_id, 2);
  EXPECT_EQ(a.im_id, 3);
  EXPECT_EQ(a.hypothesis.model_id, 1);
  EXPECT_DOUBLE_EQ(a.hypothesis.prior_score, 1.0);
  EXPECT_DOUBLE_EQ(a.time, 1.0);
  EXPECT_EQ(a.line, 2);
  // Row-major R, projected onto the nearest rotation (this row deviates by 2.9e-4 as stored).
  EXPECT_NEAR(a.hypothesis.T_cam_model.R(0, 0), 0.87547542, 3e-4);
  EXPECT_NEAR(a.hypothesis.T_cam_model.R(1, 2), -0.52974822, 3e-4);
  for (const auto& row : r->rows) EXPECT_TRUE(row.hypothesis.T_cam_model.validate(1e-12).ok());
  EXPECT_TRUE(
      a.hypothesis.T_cam_model.t.isApprox(Eigen::Vector3d(0.16168945982, -0.11374032768, 1.11283112737), 1e-12));
  // The last row has only 6 digits (still orthonormal within 1e-4).
  EXPECT_EQ(r->rows[7].hypothesis.model_id, 12);
  EXPECT_EQ(r->rows[7].line, 9);
  EXPECT_NEAR(r->rows[7].hypothesis.T_cam_model.t.z(), 1.00097, 1e-12);
}

TEST(CoreCsv, WriteReadRoundTripKeepsMicrometres) {
  Result<BopResults> src = read_bop_results(data(kRows));
  ASSERT_TRUE(src.ok());
  std::vector<BopResultRow> rows = src->rows;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2, 2);
  for (auto& r : rows) {
    r.hypothesis.T_cam_model.t += Eigen::Vector3d(u(rng), u(rng), u(rng)) * 1e-3;  // not on a mm grid
    r.hypothesis.prior_score = 0.123456789;
    r.time = 0.0421;
  }
  rows[3].time = -1;
  test::TempDir dir;
  const std::string path = dir.file("hvs-icp_lmo-test.csv");
  ASSERT_TRUE(write_bop_results(path, rows).ok());
  EXPECT_EQ(test::read_bytes(path).substr(0, 37), "scene_id,im_id,obj_id,score,R,t,time\n");
  Result<BopResults> back = read_bop_results(path);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_TRUE(back->errors.empty());
  ASSERT_EQ(back->rows.size(), rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    const auto& a = rows[i];
    const auto& b = back->rows[i];
    EXPECT_EQ(b.scene_id, a.scene_id);
    EXPECT_EQ(b.im_id, a.im_id);
    EXPECT_EQ(b.hypothesis.model_id, a.hypothesis.model_id);
    EXPECT_NEAR(b.hypothesis.prior_score, a.hypothesis.prior_score, 1e-9);
    EXPECT_NEAR(b.time, a.time, 1e-9);
    EXPECT_LT((b.hypothesis.T_cam_model.R - a.hypothesis.T_cam_model.R).cwiseAbs().maxCoeff(), 1e-8);
    EXPECT_LT((b.hypothesis.T_cam_model.t - a.hypothesis.T_cam_model.t).cwiseAbs().maxCoeff(), 1e-7);  // < 1e-6 m
  }
  std::vector<BopResultRow> bad = {rows[0]};
  bad[0].hypothesis.T_cam_model.t.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(write_bop_results(path, bad).message(), HasSubstr("non-finite"));
  EXPECT_THAT(write_bop_results(dir.file("no/such/dir.csv"), rows).message(),
              HasSubstr("cannot open the file for writing"));
}

TEST(CoreCsv, BadRowsAreReportedAndGoodRowsKept) {
  const std::string good = test::read_bytes(data(kRows));  // header + 8 rows, each ending in \n
  const std::string R = "1 0 0 0 1 0 0 0 1";
  const std::string extra = std::string("2,3,5,0.5,") + R + ",1 2 3\n" +    // line 10: 6 fields
                            "2,3,5,0.5," + R + ",1 2 3,0.1,9\n" +           // 11: 8 fields
                            "2,3,5,0.5,1 0 0 0 1 0 0 0 1.2,1 2 3,0.1\n" +   // 12: not orthonormal
                            "2,3,5,abc," + R + ",1 2 3,0.1\n" +             // 13: bad score
                            "2,3,5,0.5," + R + ",1 2 nan,0.1\n" +           // 14: NaN in t
                            "2,-3,5,0.5," + R + ",1 2 3,0.1\n" +            // 15: negative id
                            "2,3,5,0.5,1 0 0 0 1 0 0 0," + "1 2 3,0.1\n" +  // 16: 8 numbers in R
                            "2,3,5.5,0.5," + R + ",1 2 3,0.1\n" +           // 17: obj_id not an int
                            "\n" +                                          // 18: empty, skipped
                            "2,3,5,0.5," + R + ",1 2 3,inf\n" +             // 19: inf time
                            "7,8,9,0.25," + R + ",10 20 30,0.5\r\n";        // 20: good (CRLF)
  test::TempDir dir;
  const std::string path = dir.file("mixed.csv");
  test::write_bytes(path, good + extra);
  Result<BopResults> r = read_bop_results(path);
  ASSERT_TRUE(r.ok()) << r.message();
  ASSERT_EQ(r->rows.size(), 9u);
  EXPECT_EQ(r->rows[8].line, 20);
  EXPECT_EQ(r->rows[8].hypothesis.model_id, 9);
  EXPECT_TRUE(r->rows[8].hypothesis.T_cam_model.t.isApprox(Eigen::Vector3d(0.01, 0.02, 0.03)));
  ASSERT_EQ(r->errors.size(), 9u);
  const std::vector<std::pair<int, std::string>> expected = {
      {10, "expected 7 comma-separated fields, got 6"},
      {11, "expected 7 comma-separated fields, got 8"},
      {12, "rotation is not orthonormal"},
      {13, "score 'abc' is not a number"},
      {14, "t contains a non-finite number"},
      {15, "im_id -3 is negative"},
      {16, "R has 8 numbers, expected 9"},
      {17, "obj_id '5.5' is not an integer"},
      {19, "time is not finite"},
  };
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(r->errors[i].line, expected[i].first);
    EXPECT_THAT(r->errors[i].message, HasSubstr(path + ":" + std::to_string(expected[i].first) + ": "));
    EXPECT_THAT(r->errors[i].message, HasSubstr(expected[i].second));
  }
  Result<BopResults> capped = read_bop_results(path, 3);
  ASSERT_TRUE(capped.ok());
  EXPECT_EQ(capped->rows.size(), 3u);
  EXPECT_THAT(capped->errors.back().message, HasSubstr("more than 3 rows"));
}

TEST(CoreCsv, FailsOnlyOnUnreadableFilesAndWrongHeaders) {
  test::TempDir dir;
  EXPECT_EQ(read_bop_results(dir.file("none.csv")).message(), dir.file("none.csv") + ": file does not exist");
  test::write_bytes(dir.file("h.csv"), "scene_id,im_id,obj_id,score,R,t\n2,3,1,1.0,1 0 0 0 1 0 0 0 1,0 0 1\n");
  EXPECT_THAT(read_bop_results(dir.file("h.csv")).message(), HasSubstr("h.csv:1: expected the header"));
  test::write_bytes(dir.file("e.csv"), "");
  EXPECT_THAT(read_bop_results(dir.file("e.csv")).message(), HasSubstr("empty file"));
  test::write_bytes(dir.file("only.csv"), "\xEF\xBB\xBFscene_id,im_id,obj_id,score,R,t,time\r\n");
  Result<BopResults> only = read_bop_results(dir.file("only.csv"));
  ASSERT_TRUE(only.ok()) << only.message();
  EXPECT_TRUE(only->rows.empty());
}

}  // namespace
}  // namespace hvs
