// Change detection between two synthetic depth images with sensor shadows (0 pixels): every rule of
// match/change_detection.hpp on chosen pixels, the opening, the segments and the bad-input errors.
#include <gtest/gtest.h>

#include "match/change_detection.hpp"

using namespace hvs;
using namespace hvs::match;

namespace {

const Camera kCam{50, 50, 31.5, 23.5, 64, 48};

struct Pair {
  DepthImage before{64, 48, 2.0f}, after{64, 48, 2.0f};
};

// A wall at 2 m; after: a box at 1.5 m over u 20..35, v 10..30 with its sensor shadow (after = 0) on u 36..38;
// before-unmeasured pixels inside the box, on the wall, and a 9x9 hole (u 45..53, v 5..13) where the after
// image sees a surface at 1.0 m.
Pair make_pair() {
  Pair p;
  for (int v = 10; v <= 30; ++v)
    for (int u = 20; u <= 35; ++u) p.after.at(u, v) = 1.5f;
  for (int v = 10; v <= 30; ++v)
    for (int u = 36; u <= 38; ++u) p.after.at(u, v) = 0;  // shadow
  p.before.at(27, 20) = 0;                                 // rule 2a: inside the box
  p.before.at(10, 40) = 0;                                 // rule 2: wall, unchanged
  p.before.at(5, 5) = 0, p.after.at(5, 5) = 0;             // rule 4
  for (int v = 5; v <= 13; ++v)
    for (int u = 45; u <= 53; ++u) p.before.at(u, v) = 0, p.after.at(u, v) = 1.0f;
  return p;
}

ChangeParams raw_params() {
  ChangeParams p;
  p.opening_radius_px = 0;
  p.min_segment_px = 1;
  return p;
}

}  // namespace

TEST(ChangeDetection, DefaultsAreValid) { EXPECT_TRUE(ChangeParams{}.validate().ok()); }

TEST(ChangeDetection, ThresholdGrowsWithDepthSquared) {
  ChangeParams p;
  EXPECT_FLOAT_EQ(change_threshold(p, 1.0f), 0.01f);          // abs term wins near
  EXPECT_FLOAT_EQ(change_threshold(p, 4.0f), 0.003f * 16.0f);  // rel * z^2 far
  Pair far;
  far.before = DepthImage(64, 48, 4.0f);
  far.after = far.before;
  far.after.at(3, 3) = 3.96f;  // 4 cm nearer: below 4.8 cm at 4 m
  far.after.at(6, 3) = 3.94f;  // 6 cm nearer
  auto r = detect_changes(far.before, far.after, kCam, raw_params());
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->changed.at(3, 3), 0);
  EXPECT_EQ(r->changed.at(6, 3), 1);
}

TEST(ChangeDetection, RulesForUnmeasuredPixels) {
  const Pair p = make_pair();
  auto r = detect_changes(p.before, p.after, kCam, raw_params());
  ASSERT_TRUE(r.ok()) << r.message();
  const Mask& c = r->changed;
  EXPECT_EQ(c.at(25, 15), 1);  // rule 1: both measured, 0.5 m nearer
  EXPECT_EQ(c.at(5, 40), 0);   // rule 1: unchanged wall
  EXPECT_EQ(c.at(27, 20), 1);  // rule 2a: unmeasured before, 8 changed neighbours
  EXPECT_EQ(c.at(10, 40), 0);  // rule 2: unmeasured before, after on the wall's depth
  EXPECT_EQ(c.at(37, 20), 0);  // rule 3: shadow (after = 0) is never new
  EXPECT_EQ(c.at(5, 5), 0);    // rule 4: neither measured
  EXPECT_EQ(c.at(45, 5), 1);   // rule 2b: hole edge, nearer than the wall around it
  EXPECT_EQ(c.at(47, 7), 1);   // rule 2b: 3 px inside the hole, the wall is still within window_px
  EXPECT_EQ(c.at(49, 9), 0);   // centre of the hole: no before-surface within 3 px, no changed neighbours
  EXPECT_EQ(c.at(48, 8), 0);   // 4 px from the hole's edge: also out of the window
  // Exactly the box (336 px) and the hole minus its 3x3 centre (72 px) are changed.
  int n = 0;
  for (uint8_t m : c.data) n += m;
  EXPECT_EQ(n, 16 * 21 + 81 - 9);
}

TEST(ChangeDetection, OpeningAndSegments) {
  Pair p = make_pair();
  p.after.at(2, 44) = 1.0f;  // a single-pixel speck: the opening removes it
  ChangeParams prm;
  prm.min_segment_px = 20;
  auto r = detect_changes(p.before, p.after, kCam, prm);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->changed.at(2, 44), 1);
  EXPECT_EQ(r->mask.at(2, 44), 0);
  ASSERT_EQ(r->segments.size(), 2u);
  const Segment& box = r->segments[0];
  EXPECT_EQ(box.pixels.size(), 16u * 21u);
  EXPECT_EQ(box.rect.u0, 20);
  EXPECT_EQ(box.rect.v0, 10);
  EXPECT_EQ(box.rect.width, 16);
  EXPECT_EQ(box.rect.height, 21);
  ASSERT_EQ(box.points.size(), box.pixels.size());
  // Pixel (20, 10) at 1.5 m: x = (20 - 31.5) / 50 * 1.5.
  EXPECT_NEAR(box.points.front().x(), (20 - 31.5) / 50 * 1.5, 1e-6);
  EXPECT_NEAR(box.points.front().z(), 1.5, 1e-6);
  // The hole segment is a 3 px wide ring (72 px); the opening may only trim it.
  EXPECT_LE(r->segments[1].pixels.size(), 72u);
  EXPECT_GE(r->segments[1].pixels.size(), 20u);
}

TEST(ChangeDetection, BadInput) {
  Pair p = make_pair();
  DepthImage small(10, 10, 1.0f);
  auto r1 = detect_changes(p.before, small, kCam);
  ASSERT_FALSE(r1.ok());
  EXPECT_NE(r1.message().find("after image is 10x10"), std::string::npos) << r1.message();
  ChangeParams bad;
  bad.abs_threshold_m = 0;
  auto r2 = detect_changes(p.before, p.after, kCam, bad);
  ASSERT_FALSE(r2.ok());
  EXPECT_NE(r2.message().find("abs_threshold_m must be finite and > 0"), std::string::npos) << r2.message();
  bad = {};
  bad.rel_threshold_per_m = -1;
  EXPECT_NE(bad.validate().message().find("rel_threshold_per_m"), std::string::npos);
  bad = {};
  bad.min_segment_px = 0;
  EXPECT_NE(bad.validate().message().find("min_segment_px"), std::string::npos);
  p.after.at(3, 4) = std::numeric_limits<float>::quiet_NaN();
  auto r3 = detect_changes(p.before, p.after, kCam);
  ASSERT_FALSE(r3.ok());
  EXPECT_NE(r3.message().find("pixel (3, 4)"), std::string::npos) << r3.message();
}
