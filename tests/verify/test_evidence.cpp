// The CPU evidence reference (render/evidence.hpp) on hand-made tiles and frames: every pixel class, the
// depth tolerance th(z), the colour cue (hue vs intensity), every site visibility case and the NCC, all sums
// exact; parameter checks; the hsv tile of the CPU renderer.
#include "render/evidence.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "render/hsv.hpp"

namespace hvs {
namespace {

using ::testing::HasSubstr;

constexpr int kW = 20, kH = 10;
const Camera kCam{100, 100, 10, 5, kW, kH};

/// A frame of constant depth and colour (hue, sat, int given directly in 8 bits).
ObservedFrame make_observed(float depth, Rgba8 hsv = {0, 0, 128, 255}, bool has_color = true) {
  ObservedFrame o;
  o.camera = kCam;
  o.depth = DepthImage(kW, kH, depth);
  o.hsv = Image<Rgba8>(kW, kH, has_color ? hsv : Rgba8{});
  o.has_color = has_color;
  return o;
}

/// An empty (uncovered) tile at `roi`.
TileRender make_tile(Rect roi) {
  TileRender t;
  t.hypothesis = 0;
  t.roi = roi;
  t.depth = DepthImage(roi.width, roi.height, 0.0f);
  t.color = Image<Rgba8>(roi.width, roi.height, Rgba8{});
  t.hsv = Image<Rgba8>(roi.width, roi.height, Rgba8{});
  return t;
}

/// Covers tile pixel (u, v) at depth d with the given (hue, sat, int).
void cover(TileRender& t, int u, int v, float d, Rgba8 hsv = {0, 0, 128, 255}) {
  t.depth.at(u, v) = d;
  t.color.at(u, v) = {hsv.b, hsv.b, hsv.b, 255};
  hsv.a = 255;
  t.hsv.at(u, v) = hsv;
}

void cover_all(TileRender& t, float d, Rgba8 hsv = {0, 0, 128, 255}) {
  for (int v = 0; v < t.roi.height; ++v)
    for (int u = 0; u < t.roi.width; ++u) cover(t, u, v, d, hsv);
}

EvidenceParams exact_params() {
  EvidenceParams p;
  p.depth_inlier_m = 1.0f / 128;  // exactly representable, so the tests can sit on the boundary
  p.depth_inlier_per_m2 = 0;      // constant tolerance (the quadratic part has its own test)
  p.site_depth_m = 1.0f / 128;
  return p;
}

const Pose kIdentity{};

TEST(ScoreTile, CountsEachPixelClassExactly) {
  const EvidenceParams p = exact_params();
  const float th = p.depth_inlier_m;
  ObservedFrame obs = make_observed(1.0f);
  TileRender t = make_tile({3, 2, 6, 2});  // frame columns 3..8, rows 2..3
  // Row 0: no_depth, inlier (exact), inlier (d = th/2), inlier (d = -th/2), occluded (d = -th), conflict (d = +th).
  obs.depth.at(3, 2) = 0;
  const float d_obs[6] = {0, 1.0f, 1.0f + th / 2, 1.0f - th / 2, 1.0f - th, 1.0f + th};
  for (int u = 0; u < 6; ++u) {
    obs.depth.at(3 + u, 2) = d_obs[u];
    cover(t, u, 0, 1.0f);
  }
  // Row 1: two uncovered pixels, then occluded far in front, conflict far behind, and two more inliers.
  cover(t, 2, 1, 1.0f), obs.depth.at(5, 3) = 0.5f;
  cover(t, 3, 1, 1.0f), obs.depth.at(6, 3) = 2.0f;
  cover(t, 4, 1, 1.0f), cover(t, 5, 1, 1.0f);

  const HypothesisEvidence e = score_tile(obs, t, kIdentity, {}, /*photometric=*/true, p);
  EXPECT_EQ(e.rendered_px, 10u);
  EXPECT_EQ(e.no_depth_px, 1u);
  EXPECT_EQ(e.inlier_px, 5u);
  EXPECT_EQ(e.occluded_px, 2u);
  EXPECT_EQ(e.conflict_px, 2u);
  EXPECT_EQ(e.measured_px(), 7u);
  EXPECT_EQ(e.visible_px(), 8u);
  // All inliers are grey with equal intensity: f_C = 1 each.
  EXPECT_EQ(e.gray_px, 5u);
  EXPECT_EQ(e.hue_px, 0u);
  EXPECT_EQ(e.score_sum, 5.0);
  EXPECT_TRUE(e.photometric);
  EXPECT_TRUE(e.sites.empty());
}

TEST(ScoreTile, DepthToleranceGrowsWithTheSquareOfTheDepth) {
  EvidenceParams p;
  p.depth_inlier_m = 1.0f / 128;     // floor
  p.depth_inlier_per_m2 = 1.0f / 64;  // th(z) = z^2 / 64: 1/64 at 1 m, 1/16 at 2 m, floor below sqrt(1/2) m
  EXPECT_EQ(depth_tolerance(p, 2.0f), 1.0f / 16);
  EXPECT_EQ(depth_tolerance(p, 1.0f), 1.0f / 64);
  EXPECT_EQ(depth_tolerance(p, 0.5f), 1.0f / 128);
  // Rendered at 2 m: observed 5 cm farther is still an inlier, 1/16 m farther (= th) a conflict.
  ObservedFrame obs = make_observed(2.05f);
  TileRender t = make_tile({0, 0, 3, 1});
  cover_all(t, 2.0f);
  obs.depth.at(1, 0) = 2.0f + 1.0f / 16;
  obs.depth.at(2, 0) = 2.0f - 1.0f / 16;
  HypothesisEvidence e = score_tile(obs, t, kIdentity, {}, false, p);
  EXPECT_EQ(e.inlier_px, 1u);
  EXPECT_EQ(e.conflict_px, 1u);
  EXPECT_EQ(e.occluded_px, 1u);
  // The same 5 cm at 0.5 m is far outside the floor.
  obs = make_observed(0.55f);
  cover_all(t, 0.5f);
  e = score_tile(obs, t, kIdentity, {}, false, p);
  EXPECT_EQ(e.conflict_px, 3u);
}

TEST(ScoreTile, ColourCueUsesHueWhereBothAreSaturatedAndIntensityElsewhere) {
  const EvidenceParams p = exact_params();
  ASSERT_EQ(min_saturation8(p.min_saturation), 39u);  // ceil(0.15 * 255)
  ObservedFrame obs = make_observed(1.0f, {250, 200, 100, 255});
  TileRender t = make_tile({0, 0, 5, 1});
  cover(t, 0, 0, 1.0f, {10, 200, 90, 0});   // hue 10 vs 250: circular distance 16 -> 112 / 128
  cover(t, 1, 0, 1.0f, {122, 39, 90, 0});   // hue 122 vs 250: distance 128 (opposite) -> 0; sat 39 is enough
  cover(t, 2, 0, 1.0f, {10, 38, 70, 0});    // sat 38 < 39: intensity 70 vs 100 -> 225 / 255
  cover(t, 3, 0, 1.0f, {250, 255, 100, 0}); // same hue -> 1
  cover(t, 4, 0, 1.0f, {0, 0, 255, 0});     // grey, intensity 255 vs 100 -> 100 / 255
  obs.hsv.at(4, 0) = {0, 0, 100, 255};      // observed unsaturated there too
  HypothesisEvidence e = score_tile(obs, t, kIdentity, {}, true, p);
  EXPECT_EQ(e.inlier_px, 5u);
  EXPECT_EQ(e.hue_px, 3u);
  EXPECT_EQ(e.hue_agree_px, 1u);  // only the same hue: 16 steps is beyond hue_agreement8 = 10
  EXPECT_EQ(e.gray_px, 2u);
  EXPECT_EQ(e.hue_sum, (112.0 + 0.0 + 128.0) / 128.0);
  EXPECT_EQ(e.gray_sum, (225.0 + 100.0) / 255.0);
  EXPECT_EQ(e.score_sum, e.hue_sum + e.gray_sum);

  // An observed pixel below the threshold turns a hue pixel into a grey one.
  obs.hsv.at(0, 0) = {250, 38, 90, 255};
  e = score_tile(obs, t, kIdentity, {}, true, p);
  EXPECT_EQ(e.hue_px, 2u);
  EXPECT_EQ(e.gray_px, 3u);
  EXPECT_EQ(e.gray_sum, (255.0 + 225.0 + 100.0) / 255.0);
}

TEST(ScoreTile, AHuePixelAgreesWithinTheAgreementDistanceInEightBitsAcrossTheWrap) {
  EvidenceParams p = exact_params();
  ASSERT_EQ(hue_agreement8(p.hue_agreement_deg), 10u);            // 15 degrees: floor(10.67)
  EXPECT_EQ(hue_agreement8(10 * 360.0f / 256), 10u);              // exactly 10 steps
  EXPECT_EQ(hue_agreement8(0.5f), 0u);                            // below one step: the same hue only
  EXPECT_DOUBLE_EQ(hue_chance_agreement(p.hue_agreement_deg), 21.0 / 256);
  ObservedFrame obs = make_observed(1.0f, {250, 200, 100, 255});
  TileRender t = make_tile({0, 0, 5, 1});
  cover(t, 0, 0, 1.0f, {4, 200, 90, 0});    // 250 -> 4 across the wrap: 10 steps, agrees
  cover(t, 1, 0, 1.0f, {5, 200, 90, 0});    // 11 steps: does not
  cover(t, 2, 0, 1.0f, {240, 200, 90, 0});  // 10 steps the other way: agrees
  cover(t, 3, 0, 1.0f, {239, 200, 90, 0});  // 11: does not
  cover(t, 4, 0, 1.0f, {250, 20, 90, 0});   // unsaturated: a grey pixel, never counted
  HypothesisEvidence e = score_tile(obs, t, kIdentity, {}, true, p);
  EXPECT_EQ(e.hue_px, 4u);
  EXPECT_EQ(e.hue_agree_px, 2u);
  p.hue_agreement_deg = 0.5f;
  EXPECT_EQ(score_tile(obs, t, kIdentity, {}, true, p).hue_agree_px, 0u);
  p.hue_agreement_deg = 90;
  EXPECT_EQ(score_tile(obs, t, kIdentity, {}, true, p).hue_agree_px, 4u);
}

TEST(ScoreTile, WithoutColourTheDepthAloneDecides) {
  const EvidenceParams p = exact_params();
  TileRender t = make_tile({0, 0, 4, 1});
  for (int u = 0; u < 3; ++u) cover(t, u, 0, 1.0f, {0, 200, 255, 0});
  const std::vector<CorrelationSite> sites = {CorrelationSite{{0, 0, 1}, {0, 0, -1}, "s"}};
  // Model without colour.
  const ObservedFrame coloured = make_observed(1.0f, {128, 200, 0, 255});
  HypothesisEvidence e = score_tile(coloured, t, kIdentity, sites, /*photometric=*/false, p);
  EXPECT_FALSE(e.photometric);
  EXPECT_EQ(e.inlier_px, 3u);
  EXPECT_EQ(e.hue_px + e.gray_px, 0u);
  EXPECT_EQ(e.score_sum, 3.0);
  EXPECT_TRUE(e.sites.empty());
  // Frame without colour.
  e = score_tile(make_observed(1.0f, {}, /*has_color=*/false), t, kIdentity, sites, true, p);
  EXPECT_FALSE(e.photometric);
  EXPECT_EQ(e.score_sum, 3.0);
  EXPECT_TRUE(e.sites.empty());
}

TEST(ScoreTile, EmptyOrInconsistentTilesGiveNoEvidence) {
  const ObservedFrame obs = make_observed(1.0f);
  TileRender empty;
  EXPECT_EQ(score_tile(obs, empty, kIdentity, {}, true, {}).rendered_px, 0u);
  TileRender bad = make_tile({0, 0, 4, 4});
  cover_all(bad, 1.0f);
  bad.depth = DepthImage(3, 4, 1.0f);
  EXPECT_EQ(score_tile(obs, bad, kIdentity, {}, true, {}).rendered_px, 0u);
  TileRender outside = make_tile({kW - 2, 0, 4, 4});  // sticks out of the frame
  cover_all(outside, 1.0f);
  EXPECT_EQ(score_tile(obs, outside, kIdentity, {}, true, {}).rendered_px, 0u);
}

TEST(ScoreTile, FallsBackToTheColourWhenTheTileHasNoHsv) {
  const ObservedFrame obs = make_observed(1.0f, hsv8(Rgb8{200, 40, 40}));
  TileRender t = make_tile({0, 0, 2, 1});
  t.depth.data = {1.0f, 1.0f};
  t.color.data = {{200, 40, 40, 255}, {200, 40, 40, 255}};
  t.hsv = {};
  const HypothesisEvidence e = score_tile(obs, t, kIdentity, {}, true, exact_params());
  EXPECT_EQ(e.hue_px, 2u);
  EXPECT_EQ(e.hue_sum, 2.0);
}

TEST(ProjectSite, RoundsHalfUpAndFlagsPointsBehindTheCamera) {
  // fx = 128 and X = +-1/256 at Z = 1 put the projection exactly on a half pixel: 10.5 -> 11, 9.5 -> 10.
  const Camera cam{128, 128, 10, 5, kW, kH};
  const float q = 1.0f / 256;
  SiteProjection s = project_site(cam, kIdentity, CorrelationSite{{q, -3 * q, 1.0f}, {}, ""});
  EXPECT_TRUE(s.in_front);
  EXPECT_EQ(s.u, 11);
  EXPECT_EQ(s.v, 4);  // -1.5 + 5 = 3.5 -> 4
  EXPECT_FLOAT_EQ(s.z, 1.0f);
  s = project_site(cam, kIdentity, CorrelationSite{{-q, 0, 1.0f}, {}, ""});
  EXPECT_EQ(s.u, 10);
  Pose moved;
  moved.t = {0, 0, -2};
  s = project_site(cam, moved, CorrelationSite{{0, 0, 1.0f}, {}, ""});
  EXPECT_FALSE(s.in_front);
  EXPECT_FLOAT_EQ(s.z, -1.0f);
}

/// Intensity pattern a(u, v) of the window tests: a ramp with a step, not symmetric.
uint8_t pattern(int u, int v) { return static_cast<uint8_t>(20 + 7 * u + (v > 4 ? 60 : 0) + (u * v) % 5); }

class ScoreSites : public ::testing::Test {
 protected:
  void SetUp() override {
    obs = make_observed(1.0f);
    tile = make_tile({0, 0, kW, kH});
    for (int v = 0; v < kH; ++v)
      for (int u = 0; u < kW; ++u) {
        cover(tile, u, v, 1.0f, {0, 0, pattern(u, v), 0});
        obs.hsv.at(u, v) = {0, 0, pattern(u, v), 255};
      }
    params = exact_params();
    params.ncc_window = 5;
  }
  SiteEvidence one(const CorrelationSite& s) {
    const HypothesisEvidence e = score_tile(obs, tile, kIdentity, {s}, true, params);
    EXPECT_EQ(e.sites.size(), 1u);
    return e.sites.empty() ? SiteEvidence{} : e.sites[0];
  }
  ObservedFrame obs;
  TileRender tile;
  EvidenceParams params;
};

const CorrelationSite kCentre{{0, 0, 1}, {0, 0, -1}, "centre"};  // projects to (10, 5)

TEST_F(ScoreSites, IdenticalWindowsCorrelatePerfectly) {
  const SiteEvidence s = one(kCentre);
  EXPECT_EQ(s.visibility, SiteVisibility::Visible);
  EXPECT_EQ(s.u, 10);
  EXPECT_EQ(s.v, 5);
  EXPECT_EQ(s.site, 0);
  EXPECT_NEAR(s.ncc, 1.0f, 1e-6);
}

TEST_F(ScoreSites, NccMatchesTheIntegerBoxSums) {
  // Observed = inverted pattern -> ncc -1; then an independent pattern, checked against a hand computation.
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) obs.hsv.at(u, v).b = static_cast<uint8_t>(255 - pattern(u, v));
  EXPECT_NEAR(one(kCentre).ncc, -1.0f, 1e-6);
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) obs.hsv.at(u, v).b = static_cast<uint8_t>((u * 37 + v * 91) % 256);
  int64_t n = 0, sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  for (int v = 3; v <= 7; ++v)
    for (int u = 8; u <= 12; ++u) {
      const int64_t a = pattern(u, v), b = (u * 37 + v * 91) % 256;
      ++n, sa += a, sb += b, saa += a * a, sbb += b * b, sab += a * b;
    }
  const double expected = (n * sab - sa * sb) / std::sqrt(double(n * saa - sa * sa) * double(n * sbb - sb * sb));
  EXPECT_FLOAT_EQ(one(kCentre).ncc, static_cast<float>(expected));
}

TEST_F(ScoreSites, WindowIsClippedToTheFrameAndUncoveredPixelsCountAsZero) {
  // Site at pixel (0, 0): the 5x5 window keeps 3x3 pixels. Uncover (1, 1) in the tile: a = 0 there.
  tile.color.at(1, 1).a = 0, tile.hsv.at(1, 1).a = 0;
  const CorrelationSite corner{{-0.1f, -0.05f, 1}, {0, 0, -1}, "corner"};
  int64_t n = 0, sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  for (int v = 0; v <= 2; ++v)
    for (int u = 0; u <= 2; ++u) {
      const int64_t a = (u == 1 && v == 1) ? 0 : pattern(u, v), b = pattern(u, v);
      ++n, sa += a, sb += b, saa += a * a, sbb += b * b, sab += a * b;
    }
  const double expected = (n * sab - sa * sb) / std::sqrt(double(n * saa - sa * sa) * double(n * sbb - sb * sb));
  const SiteEvidence s = one(corner);
  EXPECT_EQ(s.visibility, SiteVisibility::Visible);
  EXPECT_EQ(s.u, 0);
  EXPECT_EQ(s.v, 0);
  EXPECT_FLOAT_EQ(s.ncc, static_cast<float>(expected));
}

TEST_F(ScoreSites, OutsideTheFrameOrBehindTheCamera) {
  EXPECT_EQ(one(CorrelationSite{{0.2f, 0, 1}, {}, ""}).visibility, SiteVisibility::OutsideFrame);  // u = 30
  EXPECT_EQ(one(CorrelationSite{{0, -0.06f, 1}, {}, ""}).visibility, SiteVisibility::OutsideFrame); // v = -1
  EXPECT_EQ(one(CorrelationSite{{0, 0, -1}, {}, ""}).visibility, SiteVisibility::OutsideFrame);
}

TEST_F(ScoreSites, SelfOccludedWhenTheRenderedSurfaceIsNearer) {
  // The model's own surface at the site is 2 cm in front of it in the whole 3x3 neighbourhood.
  for (int v = 4; v <= 6; ++v)
    for (int u = 9; u <= 11; ++u) tile.depth.at(u, v) = 0.98f;
  EXPECT_EQ(one(kCentre).visibility, SiteVisibility::SelfOccluded);
  // One neighbour at the site's depth is enough to see it.
  tile.depth.at(11, 6) = 1.0f;
  EXPECT_EQ(one(kCentre).visibility, SiteVisibility::Visible);
  // Uncovered neighbourhood: self-occluded too (nothing of the model is drawn there).
  for (int v = 4; v <= 6; ++v)
    for (int u = 9; u <= 11; ++u) tile.color.at(u, v).a = 0, tile.hsv.at(u, v).a = 0;
  EXPECT_EQ(one(kCentre).visibility, SiteVisibility::SelfOccluded);
}

TEST_F(ScoreSites, NoDepthAndOccludedByTheObservedSurface) {
  obs.depth.at(10, 5) = 0;
  EXPECT_EQ(one(kCentre).visibility, SiteVisibility::NoDepth);
  obs.depth.at(10, 5) = 1.0f - 2 * params.depth_inlier_m;
  EXPECT_EQ(one(kCentre).visibility, SiteVisibility::Occluded);
  obs.depth.at(10, 5) = 1.0f - params.depth_inlier_m / 2;  // within th: still visible
  EXPECT_EQ(one(kCentre).visibility, SiteVisibility::Visible);
  obs.depth.at(10, 5) = 1.5f;  // farther: not occluded (a conflict of the pixel test, not a site case)
  EXPECT_EQ(one(kCentre).visibility, SiteVisibility::Visible);
}

TEST_F(ScoreSites, FlatWindowsHaveNoCorrelation) {
  // Observed window constant: var_b = 0.
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) obs.hsv.at(u, v).b = 77;
  EXPECT_EQ(one(kCentre).visibility, SiteVisibility::Flat);
  // Rendered window with std just below one grey level: values 0/1 alternate in a 25-pixel window.
  SetUp();
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) tile.hsv.at(u, v).b = static_cast<uint8_t>(100 + (u + v) % 2);
  EXPECT_EQ(one(kCentre).visibility, SiteVisibility::Flat);
  // A step of 2 grey levels over the window is enough contrast: var_a >= n^2.
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) tile.hsv.at(u, v).b = static_cast<uint8_t>(u < 10 ? 100 : 104);
  EXPECT_EQ(one(kCentre).visibility, SiteVisibility::Visible);
}

TEST_F(ScoreSites, AtMostMaxSitesAreScoredInModelOrder) {
  params.max_sites = 2;
  const std::vector<CorrelationSite> sites(5, kCentre);
  const HypothesisEvidence e = score_tile(obs, tile, kIdentity, sites, true, params);
  ASSERT_EQ(e.sites.size(), 2u);
  EXPECT_EQ(e.sites[0].site, 0);
  EXPECT_EQ(e.sites[1].site, 1);
}

TEST(EvidenceParams, DefaultsAreValidAndBadValuesNameTheField) {
  EXPECT_TRUE(EvidenceParams{}.validate().ok());
  auto message = [](auto mutate) {
    EvidenceParams p;
    mutate(p);
    const Status s = p.validate();
    EXPECT_FALSE(s.ok());
    return s.message();
  };
  EXPECT_THAT(message([](EvidenceParams& p) { p.depth_inlier_m = 0; }), HasSubstr("depth_inlier_m"));
  EXPECT_THAT(message([](EvidenceParams& p) { p.depth_inlier_m = NAN; }), HasSubstr("depth_inlier_m"));
  EXPECT_THAT(message([](EvidenceParams& p) { p.min_saturation = 1.5f; }), HasSubstr("min_saturation"));
  EXPECT_THAT(message([](EvidenceParams& p) { p.ncc_window = 8; }), HasSubstr("ncc_window"));
  EXPECT_THAT(message([](EvidenceParams& p) { p.ncc_window = 1; }), HasSubstr("ncc_window"));
  EXPECT_THAT(message([](EvidenceParams& p) { p.depth_inlier_per_m2 = -0.01f; }), HasSubstr("depth_inlier_per_m2"));
  EXPECT_THAT(message([](EvidenceParams& p) { p.site_depth_m = -1; }), HasSubstr("site_depth_m"));
  EXPECT_THAT(message([](EvidenceParams& p) { p.max_sites = -1; }), HasSubstr("max_sites"));
}

}  // namespace
}  // namespace hvs

#include "render/cpu_renderer.hpp"

namespace hvs {
namespace {

// The CPU reference renderer's hsv tile: hsv8 of the float shaded colour where covered, 0 elsewhere.
TEST(CpuRendererHsv, IsTheHsvOfTheShadedColourWhereCovered) {
  Model quad;
  quad.id = 1;
  const float h = 0.05f;
  quad.positions = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}};
  quad.normals.assign(4, Eigen::Vector3f(0, 0, -1));
  quad.colors = {{200, 40, 40, 255}, {40, 200, 40, 255}, {40, 40, 200, 255}, {200, 200, 40, 255}};
  quad.indices = {0, 1, 2, 0, 2, 3};
  ASSERT_TRUE(finalize_model(quad, "quad").ok());
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(quad).ok());
  const Camera cam{300, 300, 63.5, 47.5, 128, 96};
  const Pose pose{Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix(), {0, 0, 0.5}};
  auto tiles = CpuRenderer(lib).render_tiles(cam, {Hypothesis{1, pose, 1}});
  ASSERT_TRUE(tiles.ok()) << tiles.message();
  const TileRender& t = tiles->front();
  ASSERT_EQ(t.hsv.width, t.roi.width);
  ASSERT_EQ(t.hsv.height, t.roi.height);
  int covered = 0;
  for (int v = 0; v < t.roi.height; ++v)
    for (int u = 0; u < t.roi.width; ++u) {
      const Rgba8 c = t.color.at(u, v), s = t.hsv.at(u, v);
      ASSERT_EQ(s.a, c.a);
      if (!c.a) {
        ASSERT_EQ(s, Rgba8{});
        continue;
      }
      ++covered;
      // From the float colour, so within rounding of the hsv of the 8-bit colour (hue only where saturated:
      // near grey an 8-bit rounding can turn the hue a lot).
      const Rgba8 from8 = hsv8(Rgb8{c.r, c.g, c.b});
      if (from8.g >= 64) {
        EXPECT_LE(hue_distance(s.r, from8.r) * 128, 2.0f);
      }
      EXPECT_LE(std::abs(s.g - from8.g), 2);
      EXPECT_LE(std::abs(s.b - from8.b), 1);
    }
  EXPECT_GT(covered, 1000);

  // Unshaded (ambient 1) and one colour: the float colour is the albedo, whose hsv8 is known exactly.
  for (Rgba8& c : quad.colors) c = {200, 40, 40, 255};
  RenderModelLibrary flat;
  ASSERT_TRUE(flat.add(quad).ok());
  RenderParams unshaded;
  unshaded.ambient = 1.0f;
  tiles = CpuRenderer(flat, unshaded).render_tiles(cam, {Hypothesis{1, pose, 1}});
  ASSERT_TRUE(tiles.ok());
  const Rgba8 expected = hsv8(Rgb8{200, 40, 40});
  int exact = 0, n = 0;
  for (size_t i = 0; i < tiles->front().hsv.data.size(); ++i) {
    if (!tiles->front().color.data[i].a) continue;
    ++n;
    exact += tiles->front().hsv.data[i] == expected;
  }
  EXPECT_EQ(exact, n);
}

}  // namespace
}  // namespace hvs
