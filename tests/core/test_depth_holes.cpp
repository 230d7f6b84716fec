// Which depth holes the sensor could not have measured (core/depth_holes.hpp): the projector shadow of a nearer
// surface and edge dropouts are explained; holes on a face, runs longer than the shadow and runs at the border
// are not. And through prepare_observed and the evidence reference: an explained hole is hidden, not missing.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/depth_holes.hpp"
#include "render/evidence.hpp"
#include "render/observed.hpp"

namespace hvs {
namespace {

const Camera kCam{572.4, 572.4, 160, 120, 320, 240};

/// A wall at 0.9 m with a box face at 0.6 m over columns [100, 160) of every row.
DepthImage wall_and_box() {
  DepthImage d(320, 240, 0.9f);
  for (int v = 0; v < 240; ++v)
    for (int u = 100; u < 160; ++u) d.at(u, v) = 0.6f;
  return d;
}

int explained_in(const Image<uint8_t>& m, int u0, int u1, int v) {
  int n = 0;
  for (int u = u0; u < u1; ++u) n += m.at(u, v);
  return n;
}

TEST(DepthHoles, TheProjectorShadowOfANearerSurfaceIsExplained) {
  // The box's shadow on the wall: f b (1/0.6 - 1/0.9) = 572.4 x 0.075 x 0.556 = 23.9 px wide at most.
  DepthImage d = wall_and_box();
  for (int u = 160; u < 180; ++u) d.at(u, 50) = 0;  // 20 px beside the box's right edge, row 50
  for (int u = 60; u < 100; ++u) d.at(u, 60) = 0;   // 40 px beside its left edge, row 60: longer than any shadow
  auto m = explained_holes(d, kCam);
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_EQ(explained_in(*m, 160, 180, 50), 20);
  EXPECT_EQ(explained_in(*m, 60, 100, 60), 0);
  // Without a projector (time of flight) only the edge dropout is left, and 20 px is too long for one.
  DepthHoleRules tof;
  tof.projector_baseline_m = 0;
  EXPECT_EQ(explained_in(*explained_holes(d, kCam, tof), 160, 180, 50), 0);
}

TEST(DepthHoles, EdgeDropoutsAreExplainedAlongColumnsToo) {
  DepthImage d(320, 240, 0.9f);
  for (int v = 120; v < 240; ++v)
    for (int u = 0; u < 320; ++u) d.at(u, v) = 0.6f;  // a nearer surface below row 120: a horizontal edge
  d.at(40, 119) = d.at(40, 118) = 0;                  // 2 px at the edge: a dropout
  for (int v = 110; v < 120; ++v) d.at(80, v) = 0;    // 10 px: more than edge_run_px
  auto m = explained_holes(d, kCam);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->at(40, 119) + m->at(40, 118), 2);
  int long_run = 0;
  for (int v = 110; v < 120; ++v) long_run += m->at(80, v);
  EXPECT_EQ(long_run, 0);
}

TEST(DepthHolesOnAFace, AreNotExplained) {
  DepthImage d = wall_and_box();
  d.at(130, 10) = 0;                                 // one pixel on the box face
  d.at(140, 20) = d.at(141, 20) = d.at(142, 20) = 0;  // three, on the face
  d.at(250, 30) = 0;                                 // one on the wall
  for (int u = 0; u < 10; ++u) d.at(u, 40) = 0;      // a run touching the border
  auto m = explained_holes(d, kCam);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->at(130, 10), 0);
  EXPECT_EQ(explained_in(*m, 140, 143, 20), 0);
  EXPECT_EQ(m->at(250, 30), 0);
  EXPECT_EQ(explained_in(*m, 0, 10, 40), 0);
  // A small step (2 mm: two touching objects at nearly one depth) is no discontinuity either.
  DepthImage flat(320, 240, 0.9f);
  for (int v = 0; v < 240; ++v)
    for (int u = 160; u < 320; ++u) flat.at(u, v) = 0.898f;
  flat.at(160, 5) = flat.at(161, 5) = 0;
  EXPECT_EQ(explained_in(*explained_holes(flat, kCam), 160, 162, 5), 0);
  // Switched off, nothing is explained; bad rules and a size mismatch are errors.
  DepthHoleRules off;
  off.enabled = false;
  DepthImage shadow = wall_and_box();
  for (int u = 160; u < 170; ++u) shadow.at(u, 50) = 0;
  EXPECT_EQ(explained_in(*explained_holes(shadow, kCam, off), 160, 170, 50), 0);
  DepthHoleRules bad;
  bad.min_jump_m = -1;
  EXPECT_THAT(explained_holes(shadow, kCam, bad).message(), ::testing::HasSubstr("min_jump_m"));
  EXPECT_FALSE(explained_holes(DepthImage(10, 10), kCam).ok());
}

TEST(DepthHolesInTheEvidence, AShadowIsHiddenAndAHoleOnTheFaceIsMissing) {
  // A hypothesis of the wall behind the box, over columns [150, 200) of rows [40, 60): the box hides 10 columns,
  // its shadow holes 20 more, and the wall itself has 5 random holes. The shadow must not count against it.
  Frame f;
  f.camera = kCam;
  f.depth = wall_and_box();
  for (int v = 40; v < 60; ++v)
    for (int u = 160; u < 180; ++u) f.depth.at(u, v) = 0;
  for (int k = 0; k < 5; ++k) f.depth.at(185 + 2 * k, 45) = 0;
  auto obs = prepare_observed(f);
  ASSERT_TRUE(obs.ok()) << obs.message();
  EXPECT_EQ(obs->depth.at(170, 50), kExplainedHoleDepth);
  EXPECT_EQ(obs->depth.at(185, 45), 0.0f);
  TileRender t;
  t.roi = {150, 40, 50, 20};
  t.depth = DepthImage(50, 20, 0.9f);
  t.color = Image<Rgba8>(50, 20, Rgba8{128, 128, 128, 255});
  t.hsv = Image<Rgba8>(50, 20, Rgba8{0, 0, 128, 255});
  const HypothesisEvidence e = score_tile(*obs, t, Pose{}, {}, false, EvidenceParams{});
  EXPECT_EQ(e.rendered_px, 1000u);
  EXPECT_EQ(e.no_depth_px, 5u);                    // only the holes on the wall
  EXPECT_EQ(e.occluded_px, 10u * 20 + 20u * 20);  // the box in front, and its shadow
  EXPECT_EQ(e.inlier_px, 1000u - 5 - 600);
  // With the rule off, the shadow's 400 pixels are missing.
  EvidenceParams off;
  off.holes.enabled = false;
  auto raw = prepare_observed(f, 1, off.holes);
  const HypothesisEvidence r = score_tile(*raw, t, Pose{}, {}, false, off);
  EXPECT_EQ(r.no_depth_px, 405u);
}

}  // namespace
}  // namespace hvs
