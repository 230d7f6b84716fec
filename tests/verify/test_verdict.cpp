// Verdicts (verify/verdict.hpp): the defaults are valid, bad params name the field, and judge() checks in its
// documented order (NotVisible, TooManyConflicts, TooFewInliers, HueMismatch, SiteBelowThreshold).
#include "verify/verdict.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

namespace hvs {
namespace {

using ::testing::HasSubstr;

TEST(VerifyParams, DefaultsAreValidAndBadValuesNameTheField) {
  EXPECT_TRUE(VerifyParams{}.validate().ok());
  auto message = [](auto mutate) {
    VerifyParams p;
    mutate(p);
    const Status s = p.validate();
    EXPECT_FALSE(s.ok());
    return s.message();
  };
  EXPECT_THAT(message([](VerifyParams& p) { p.min_visible_fraction = -0.1; }), HasSubstr("min_visible_fraction"));
  EXPECT_THAT(message([](VerifyParams& p) { p.min_inlier_fraction = 2; }), HasSubstr("min_inlier_fraction"));
  EXPECT_THAT(message([](VerifyParams& p) { p.max_conflict_fraction = NAN; }), HasSubstr("max_conflict_fraction"));
  EXPECT_THAT(message([](VerifyParams& p) { p.min_hue_consistency = 1.2; }), HasSubstr("min_hue_consistency"));
  EXPECT_THAT(message([](VerifyParams& p) { p.min_site_ncc = -3; }), HasSubstr("min_site_ncc"));
  EXPECT_THAT(message([](VerifyParams& p) { p.min_hue_agreement_over_chance = -1; }),
              HasSubstr("min_hue_agreement_over_chance"));
  // Above 1 / chance the threshold would exceed 1: no hypothesis could pass.
  EXPECT_THAT(message([](VerifyParams& p) { p.min_hue_agreement_over_chance = 256.0 / 21 + 0.01; }),
              HasSubstr("min_hue_agreement_over_chance"));
  EXPECT_THAT(message([](VerifyParams& p) { p.evidence.hue_agreement_deg = 0; }),
              HasSubstr("evidence.hue_agreement_deg"));
  EXPECT_THAT(message([](VerifyParams& p) { p.evidence.hue_agreement_deg = 91; }),
              HasSubstr("evidence.hue_agreement_deg"));
  EXPECT_THAT(message([](VerifyParams& p) { p.evidence.ncc_window = 4; }), HasSubstr("evidence.ncc_window"));
}

/// Evidence that passes every check of the defaults.
HypothesisEvidence good_evidence() {
  HypothesisEvidence e;
  e.rendered_px = 1000, e.inlier_px = 900, e.conflict_px = 20, e.occluded_px = 30, e.no_depth_px = 50;
  e.hue_px = 500, e.gray_px = 400, e.hue_sum = 480, e.gray_sum = 380, e.score_sum = 860;
  e.hue_agree_px = 400;
  e.sites = {SiteEvidence{0, SiteVisibility::Visible, 0.9f, 5, 5}, SiteEvidence{1, SiteVisibility::Occluded, -1, 6, 6}};
  return e;
}

TEST(Judge, AcceptsGoodEvidenceAndReportsItsNumbers) {
  const Verdict v = judge(good_evidence(), VerifyParams{});
  EXPECT_TRUE(v.accepted) << v.detail;
  EXPECT_EQ(v.reason, RejectReason::None);
  EXPECT_DOUBLE_EQ(v.inlier_fraction, 900.0 / 970);  // of the unhidden pixels: depth holes count against it
  EXPECT_DOUBLE_EQ(v.conflict_fraction, 20.0 / 920);
  EXPECT_DOUBLE_EQ(v.score, 860.0 / 920);
  EXPECT_DOUBLE_EQ(v.hue_consistency, 480.0 / 500);
  EXPECT_DOUBLE_EQ(v.hue_agreement, 400.0 / 500);
  EXPECT_THAT(v.detail, HasSubstr("agreement 0.800"));
  EXPECT_EQ(v.sites_visible, 1);
  EXPECT_FLOAT_EQ(v.min_site_ncc, 0.9f);  // the occluded site's -1 does not count
  EXPECT_STREQ(reason_name(v.reason), "accepted");
}

TEST(Judge, ChecksInTheDocumentedOrder) {
  const VerifyParams p;
  HypothesisEvidence e = good_evidence();
  // Everything wrong at once: NotVisible wins, with score 0.
  e.inlier_px = 10, e.conflict_px = 90, e.hue_sum = 0, e.sites[0].ncc = -1;
  Verdict v = judge(e, p);
  EXPECT_EQ(v.reason, RejectReason::NotVisible);
  EXPECT_EQ(v.score, 0);
  EXPECT_STREQ(reason_name(v.reason), "not_visible");
  // Enough measured: conflicts come before inliers.
  e.inlier_px = 300, e.conflict_px = 600;
  v = judge(e, p);
  EXPECT_EQ(v.reason, RejectReason::TooManyConflicts) << v.detail;
  EXPECT_THAT(v.detail, HasSubstr("conflicts"));
  // Few conflicts, but most of the unhidden area has no depth to confirm it.
  e = good_evidence();
  e.rendered_px = 1000, e.occluded_px = 0, e.no_depth_px = 400, e.inlier_px = 550, e.conflict_px = 50;
  v = judge(e, p);
  EXPECT_EQ(v.reason, RejectReason::TooFewInliers) << v.detail;
  EXPECT_DOUBLE_EQ(v.inlier_fraction, 0.55);
  EXPECT_STREQ(reason_name(v.reason), "too_few_inliers");
  // Depth fine, hue wrong.
  e = good_evidence();
  e.hue_sum = 0.1 * e.hue_px;
  v = judge(e, p);
  EXPECT_EQ(v.reason, RejectReason::HueMismatch) << v.detail;
  EXPECT_STREQ(reason_name(v.reason), "hue_mismatch");
  // Too few hue pixels: hue not judged.
  e.hue_px = p.min_hue_px - 1;
  v = judge(e, p);
  EXPECT_TRUE(v.accepted) << v.detail;
  EXPECT_EQ(v.hue_consistency, -1);
  EXPECT_EQ(v.hue_agreement, -1);
  // Depth and hue fine, a site correlates poorly.
  e = good_evidence();
  e.sites[0].ncc = static_cast<float>(p.min_site_ncc - 0.1);
  v = judge(e, p);
  EXPECT_EQ(v.reason, RejectReason::SiteBelowThreshold) << v.detail;
  // No visible site: nothing to judge.
  e.sites[0].visibility = SiteVisibility::Flat;
  v = judge(e, p);
  EXPECT_TRUE(v.accepted);
  EXPECT_EQ(v.min_site_ncc, 2);
  EXPECT_EQ(v.sites_visible, 0);
}

TEST(Judge, ANearButWrongHueIsAMismatchThatTheMeanAloneAccepts) {
  // A red model (hue 0) on an orange surface (hue 30 degrees, 8-bit distance 21): every hue pixel has
  // f_C = (128 - 21) / 128 = 0.836, above min_hue_consistency, and none is within 15 degrees.
  const VerifyParams p;
  ASSERT_EQ(hue_agreement8(p.evidence.hue_agreement_deg), 10u);
  ASSERT_DOUBLE_EQ(hue_chance_agreement(p.evidence.hue_agreement_deg), 21.0 / 256);
  HypothesisEvidence e = good_evidence();
  e.hue_sum = e.hue_px * (128 - 21) / 128.0;
  e.hue_agree_px = 0;
  e.score_sum = e.hue_sum + e.gray_sum;
  Verdict v = judge(e, p);
  EXPECT_EQ(v.reason, RejectReason::HueMismatch) << v.detail;
  EXPECT_GT(v.hue_consistency, p.min_hue_consistency);
  EXPECT_EQ(v.hue_agreement, 0);
  EXPECT_THAT(v.detail, HasSubstr("hue agreement 0.000 < 0.082"));
  // The rule off: the mean alone accepts it.
  VerifyParams mean_only = p;
  mean_only.min_hue_agreement_over_chance = 0;
  EXPECT_TRUE(judge(e, mean_only).accepted);
  // Agreement exactly at chance (unrelated colours) passes, one pixel less does not.
  e.hue_agree_px = 21 * e.hue_px / 256;  // 41 of 500: 0.082 < 21/256 = 0.0820..., so one more is needed
  EXPECT_EQ(judge(e, p).reason, RejectReason::HueMismatch);
  e.hue_agree_px = 42;  // 0.084 >= 0.0820
  EXPECT_TRUE(judge(e, p).accepted) << judge(e, p).detail;
  // With the master chef can's agreement on YCB-V frame 2 (0.20) and the mean of its colour offset: accepted.
  e.hue_agree_px = 100, e.hue_sum = 0.65 * e.hue_px;
  EXPECT_TRUE(judge(e, p).accepted) << judge(e, p).detail;
}

TEST(Judge, NotVisibleWhenTooSmallAFractionIsMeasured) {
  HypothesisEvidence e = good_evidence();
  e.rendered_px = 100000;  // 920 measured of 100000: below 5 %
  EXPECT_EQ(judge(e, VerifyParams{}).reason, RejectReason::NotVisible);
  EXPECT_EQ(judge(HypothesisEvidence{}, VerifyParams{}).reason, RejectReason::NotVisible);
}

}  // namespace
}  // namespace hvs
