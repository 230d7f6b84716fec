// Scene composition on the GPU (shaders/compose.comp via GpuScorer::score_scene) against the CPU reference
// build_cells on the GPU's own tiles: identical cells (exact integer sums), on the real YCB-Video frame with
// decoys at full resolution and on a grid of stride 2, across several atlas pages, with a record buffer that
// has to grow; the host composition (GpuRendererOptions::compose_on, lavapipe's default) on the same tiles gives the
// same cells; and the same best scene from the GPU and the CPU backends.
#include <algorithm>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "render/cpu_renderer.hpp"
#include "render/gpu_compose.hpp"
#include "render/gpu_scorer.hpp"
#include "tests/support/test_models.hpp"
#include "tests/support/bop_scene.hpp"
#include "tests/support/vulkan_test.hpp"
#include "verify/gpu_backend.hpp"

namespace hvs {
namespace {

class GpuSceneTest : public test::VulkanTest {
 protected:
  static void SetUpTestSuite() { scene_ = test::Scene::load("ycbv_sample", 2, 2).release(); }
  static void TearDownTestSuite() { delete scene_; }
  void release() override { scorer_.reset(); }

  /// Ground truth and decoys (tests/support/bop_scene.hpp), plus a copy of each object 20 cm in front of
  /// everything and one out of view.
  static std::vector<Hypothesis> hypotheses() {
    std::vector<Hypothesis> hyps = test::ground_truth_with_decoys(*scene_);
    for (const BopGtEntry& g : scene_->gt) hyps.push_back({g.obj_id, test::shifted(g.T_cam_model, {0.0, 0.0, -0.2}), 1});
    hyps.push_back({1, test::shifted(scene_->gt[0].T_cam_model, {5.0, 0.0, 0.0}), 1});  // out of view
    return hyps;
  }

  static GpuRendererOptions on(GpuRendererOptions options, GpuRendererOptions::ComposeOn where) {
    options.compose_on = where;
    return options;
  }

  /// GPU cells, composed on the host and then by shaders/compose.comp, against build_cells on the GPU's tiles;
  /// returns the shader's cells (scorer_ is the shader's).
  SceneCells compare(int stride, const GpuRendererOptions& options, const ComposeParams& compose) {
    return compare(stride, options, compose, hypotheses());
  }
  SceneCells compare(int stride, const GpuRendererOptions& options, const ComposeParams& compose,
                     const std::vector<Hypothesis>& hyps) {
    compare_one(stride, on(options, GpuRendererOptions::ComposeOn::Host), compose, hyps);
    return compare_one(stride, on(options, GpuRendererOptions::ComposeOn::Device), compose, hyps);
  }
  SceneCells compare_one(int stride, const GpuRendererOptions& options, const ComposeParams& compose,
                         const std::vector<Hypothesis>& hyps) {
    SCOPED_TRACE(options.compose_on == GpuRendererOptions::ComposeOn::Host ? "composed on the host"
                                                                           : "composed by compose.comp");
    auto s = GpuScorer::create(*ctx_, scene_->lib, {}, {}, options);
    EXPECT_TRUE(s.ok()) << s.message();
    if (!s) return {};
    scorer_ = std::move(s).value();
    auto obs = prepare_observed(scene_->frame, stride);
    EXPECT_TRUE(obs.ok());
    auto gpu = scorer_->score_scene(*obs, hyps, compose);
    EXPECT_TRUE(gpu.ok()) << gpu.message();
    if (!gpu) return {};
    EXPECT_EQ(scorer_->last_stats().composed_on_host, options.compose_on == GpuRendererOptions::ComposeOn::Host);
    auto tiles = scorer_->renderer().render_tiles(obs->camera, hyps);
    EXPECT_TRUE(tiles.ok());
    auto ref = build_cells(*obs, *tiles, hyps, scene_->lib, {}, compose);
    EXPECT_TRUE(ref.ok()) << ref.message();
    if (!ref) return {};
    const SceneCells& g = gpu->cells;
    EXPECT_EQ(g.stride, stride);
    EXPECT_EQ(g.photometric, ref->photometric);
    EXPECT_EQ(g.cells.size(), ref->cells.size());
    EXPECT_EQ(g.entries.size(), ref->entries.size());
    if (g.cells.size() == ref->cells.size() && g.entries.size() == ref->entries.size()) {
      for (size_t c = 0; c < g.cells.size(); ++c) {
        EXPECT_EQ(g.cells[c].pixels, ref->cells[c].pixels) << "cell " << c;
        EXPECT_EQ(g.cells[c].count, ref->cells[c].count) << "cell " << c;
      }
      EXPECT_TRUE(g.entries == ref->entries);
    }
    size_t multi = 0;
    for (const Cell& c : g.cells) multi += c.count > 1;
    EXPECT_GT(multi, 20u) << "the comparison must cover overlapping hypotheses";
    return g;
  }

  static test::Scene* scene_;
  std::unique_ptr<GpuScorer> scorer_;
};
test::Scene* GpuSceneTest::scene_ = nullptr;

TEST_F(GpuSceneTest, CellsEqualTheCpuReferenceAtFullResolution) { compare(1, {}, {}); }

TEST_F(GpuSceneTest, CellsEqualTheCpuReferenceOnAStrideTwoGridWithAGrowingRecordBuffer) {
  ComposeParams compose;
  compose.presize_records = false;
  compose.initial_record_words = 64;  // far too small: the pass must grow it and run again
  compare(2, {}, compose);
  EXPECT_GE(scorer_->last_stats().compose_reruns, 1);
}

TEST_F(GpuSceneTest, ARecordBufferSizedFromTheTilesBoundRunsEachPageOnce) {
  ComposeParams compose;
  compose.initial_record_words = 64;  // the bound, not this, sizes the buffer
  for (int stride : {1, 2}) {
    compare(stride, {}, compose);
    EXPECT_EQ(scorer_->last_stats().compose_reruns, 0) << "stride " << stride;
  }
  GpuRendererOptions small;  // groups split over pages record every pixel: a bound with min_entries 1
  small.atlas_size = 320;     // grown to the 320x240 grid, as in the test below
  compare(2, small, compose);
  EXPECT_GT(scorer_->last_stats().pages, 1);
  EXPECT_EQ(scorer_->last_stats().compose_reruns, 0);
}

TEST(RecordWordsBound, CountsEveryPixelInEnoughRoisAsAFullRecord) {
  const int w = 37, h = 23;
  const std::vector<Rect> rois = {{2, 3, 10, 8}, {8, 5, 12, 12}, {-4, -4, 9, 9}, {30, 18, 20, 20}, {9, 6, 3, 3}};
  for (uint32_t min_entries : {1u, 2u}) {
    uint64_t expected = 0;
    for (int v = 0; v < h; ++v)
      for (int u = 0; u < w; ++u) {
        uint64_t n = 0;
        for (const Rect& r : rois) n += u >= r.u0 && u < r.u0 + r.width && v >= r.v0 && v < r.v0 + r.height;
        if (n >= min_entries) expected += 2 + 3 * n;
      }
    EXPECT_EQ(gpu::record_words_bound(rois, w, h, min_entries), expected) << min_entries;
  }
  EXPECT_EQ(gpu::record_words_bound({}, w, h, 2), 0u);
  EXPECT_EQ(gpu::record_words_bound({{40, 0, 5, 5}}, w, h, 1), 0u);  // outside the grid
}

TEST_F(GpuSceneTest, CellsEqualTheCpuReferenceWithTheSupportPlaneExcluded) {
  auto obs = prepare_observed(scene_->frame, 2);
  ASSERT_TRUE(obs.ok());
  const auto plane = estimate_support_plane(*obs);
  ASSERT_TRUE(plane.has_value());
  ComposeParams with, without;
  with.exclude_plane = true;
  for (int k = 0; k < 3; ++k) with.plane[k] = static_cast<float>(plane->normal[k]);
  with.plane[3] = static_cast<float>(plane->d);
  auto count_near = [](const SceneCells& c) {
    uint64_t n = 0;
    for (const Cell& cell : c.cells)
      for (uint32_t k = 0; k < cell.count; ++k) n += (c.entries[cell.first + k].state == PixelState::Near) * cell.pixels;
    return n;
  };
  const uint64_t near_with = count_near(compare(2, {}, with));
  const uint64_t near_without = count_near(compare(2, {}, without));
  std::printf("  near pixels: %llu without the plane, %llu with it excluded\n",
              static_cast<unsigned long long>(near_without), static_cast<unsigned long long>(near_with));
  EXPECT_LT(near_with, near_without * 3 / 4);  // much of "near" is the table; the rest, decoys inside objects
  EXPECT_GT(near_with, 0u);
}

TEST_F(GpuSceneTest, PixelsWithMoreEntriesThanTheShaderKeepsStayExact) {
  // shaders/compose.comp keeps a pixel's first 16 entries from its one walk over the tiles; a pixel with more
  // walks them again. Twenty copies of one object 1 mm apart, on the real frame, give pixels of 20 entries.
  std::vector<Hypothesis> hyps = hypotheses();
  for (int k = 1; k < 20; ++k)
    hyps.push_back({scene_->gt[0].obj_id, test::shifted(scene_->gt[0].T_cam_model, {0.001 * k, 0.0, 0.0}), 1});
  const SceneCells cells = compare(1, {}, {}, hyps);
  uint32_t most = 0;
  for (const Cell& c : cells.cells) most = std::max(most, static_cast<uint32_t>(c.count));
  EXPECT_GT(most, 16u) << "the comparison must cover pixels beyond the shader's 16 kept entries";
}

TEST_F(GpuSceneTest, AGroupLargerThanAnAtlasPageIsSplitOverPagesAndStaysExact) {
  GpuRendererOptions small;
  small.atlas_size = 320;  // grown to the 320x240 grid; the 20 overlapping tiles need more than one page
  compare(2, small, {});
  EXPECT_GT(scorer_->last_stats().pages, 1);
}

TEST_F(GpuSceneTest, OverlapGroupsStayWholeOnOnePageEachWhenTheAtlasIsSmall) {
  // Two groups of six overlapping boxes, left and right in a 320x240 frame: twelve ~90-px tiles do not fit one
  // 320x320 page, six do. Each group must land whole on a page, and the cells must equal the reference.
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(test::make_box(1, 0.05, 0.05, 0.05, {220, 120, 30, 255})).ok());
  ASSERT_TRUE(lib.add(test::make_quad(9, 1.0)).ok());
  const Camera cam{300, 300, 160, 120, 320, 240};
  auto pose = [](double x, double dy, double yaw) {
    Pose p;
    p.R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()).toRotationMatrix();
    p.t = {x, dy, 0.42};
    return p;
  };
  std::vector<Hypothesis> truth = {{1, pose(-0.16, 0, 0.3), 1}, {1, pose(0.16, 0, -0.3), 1}};
  truth.push_back({9, pose(0, 0, 0), 1});
  truth.back().T_cam_model.t.z() = 0.9;
  auto full = CpuRenderer(lib).render_full(cam, truth);
  ASSERT_TRUE(full.ok());
  Frame frame{cam, full->depth, ColorImage(cam.width, cam.height)};
  for (size_t i = 0; i < full->color.data.size(); ++i)
    frame.color.data[i] = {full->color.data[i].r, full->color.data[i].g, full->color.data[i].b};
  std::vector<Hypothesis> hyps;
  for (double x : {-0.16, 0.16})
    for (int k = 0; k < 6; ++k) hyps.push_back({1, pose(x, 0.004 * k, (x < 0 ? 0.3 : -0.3) + 0.05 * k), 1});
  GpuRendererOptions small;
  small.atlas_size = 320;
  small.compose_on = GpuRendererOptions::ComposeOn::Device;  // the pages are the shader's
  auto s = GpuScorer::create(*ctx_, lib, {}, {}, small);
  ASSERT_TRUE(s.ok());
  scorer_ = std::move(s).value();
  auto obs = prepare_observed(frame, 1);
  ASSERT_TRUE(obs.ok());
  auto gpu = scorer_->score_scene(*obs, hyps, {});
  ASSERT_TRUE(gpu.ok()) << gpu.message();
  EXPECT_EQ(scorer_->last_stats().pages, 2);
  auto tiles = scorer_->renderer().render_tiles(obs->camera, hyps);
  ASSERT_TRUE(tiles.ok());
  auto ref = build_cells(*obs, *tiles, hyps, lib, {}, {});
  ASSERT_TRUE(ref.ok());
  ASSERT_EQ(gpu->cells.cells.size(), ref->cells.size());
  EXPECT_TRUE(gpu->cells.entries == ref->entries);
  size_t multi = 0;
  for (const Cell& c : gpu->cells.cells) multi += c.count > 1;
  EXPECT_GT(multi, 20u);
}

TEST_F(GpuSceneTest, CellsKeptFromTheEvidenceAreTheCellsWithTheOthersEntriesRemoved) {
  // keep (render/scene_cells.hpp CellsKeep) decides from the measured evidence which hypotheses' entries the cells
  // keep: the GPU and the CPU reference must give the cells of all hypotheses with the others' entries removed and
  // equal cells merged (keep_entries), with the same evidence, and on a split over atlas pages too.
  auto obs = prepare_observed(scene_->frame, 2);
  ASSERT_TRUE(obs.ok());
  const auto hyps = hypotheses();
  std::vector<HypothesisEvidence> seen;
  std::vector<uint8_t> flags;
  const CellsKeep keep = [&](const std::vector<HypothesisEvidence>& ev) {
    seen = ev;
    flags.assign(ev.size(), 0);
    for (size_t k = 0; k < ev.size(); ++k) flags[k] = k % 3 != 1 && ev[k].inlier_px > 0;
    return flags;
  };
  auto entries_of = [](const SceneCells& c, const std::vector<uint8_t>& f, bool kept) {
    size_t n = 0;
    for (const CellEntry& e : c.entries) n += (f[e.hyp] != 0) == kept;
    return n;
  };
  GpuRendererOptions small;
  small.atlas_size = 320;  // grown to the 320x240 grid: more than one page
  using On = GpuRendererOptions::ComposeOn;
  for (const GpuRendererOptions& options : {on({}, On::Device), on(small, On::Device), on({}, On::Host), on(small, On::Host)}) {
    SCOPED_TRACE(options.compose_on == On::Host ? "composed on the host" : "composed by compose.comp");
    auto s = GpuScorer::create(*ctx_, scene_->lib, {}, {}, options);
    ASSERT_TRUE(s.ok()) << s.message();
    scorer_ = std::move(s).value();
    auto all = scorer_->score_scene(*obs, hyps, {});
    ASSERT_TRUE(all.ok()) << all.message();
    auto some = scorer_->score_scene(*obs, hyps, {}, keep);
    ASSERT_TRUE(some.ok()) << some.message();
    ASSERT_EQ(flags.size(), hyps.size());
    ASSERT_EQ(seen.size(), hyps.size());
    for (size_t k = 0; k < hyps.size(); ++k) {
      EXPECT_EQ(seen[k].inlier_px, some->evidence[k].inlier_px) << k;  // keep saw the evidence returned
      EXPECT_EQ(some->evidence[k].inlier_px, all->evidence[k].inlier_px) << k;
      EXPECT_EQ(some->evidence[k].hue_sum, all->evidence[k].hue_sum) << k;
    }
    const size_t kept = std::count(flags.begin(), flags.end(), 1), left_out = hyps.size() - kept;
    ASSERT_GT(kept, 5u);
    ASSERT_GT(left_out, 5u);
    ASSERT_GT(entries_of(all->cells, flags, false), 0u) << "the left-out hypotheses must have entries";
    EXPECT_EQ(entries_of(some->cells, flags, false), 0u);
    const SceneCells expected = keep_entries(all->cells, flags);
    EXPECT_GT(expected.entries.size(), 20u);
    ASSERT_EQ(some->cells.cells.size(), expected.cells.size());
    for (size_t c = 0; c < expected.cells.size(); ++c) {
      EXPECT_EQ(some->cells.cells[c].pixels, expected.cells[c].pixels) << "cell " << c;
      EXPECT_EQ(some->cells.cells[c].count, expected.cells[c].count) << "cell " << c;
    }
    EXPECT_TRUE(some->cells.entries == expected.entries);
    if (options.atlas_size == small.atlas_size) {
      EXPECT_GT(scorer_->last_stats().pages, 1);
    }
  }
  // The CPU reference on the same tiles.
  auto tiles = scorer_->renderer().render_tiles(obs->camera, hyps);
  ASSERT_TRUE(tiles.ok());
  auto all = build_cells(*obs, *tiles, hyps, scene_->lib, {}, {});
  auto some = build_cells(*obs, *tiles, hyps, scene_->lib, {}, {}, &flags);
  ASSERT_TRUE(all.ok() && some.ok());
  const SceneCells expected = keep_entries(*all, flags);
  ASSERT_EQ(some->cells.size(), expected.cells.size());
  EXPECT_TRUE(some->entries == expected.entries);
  // Flags that do not cover the request are an error naming the counts.
  std::vector<uint8_t> short_flags(hyps.size() - 1, 1);
  auto bad = build_cells(*obs, *tiles, hyps, scene_->lib, {}, {}, &short_flags);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.message(), ::testing::HasSubstr("keep flags"));
  auto bad_gpu = scorer_->score_scene(*obs, hyps, {}, [&](const std::vector<HypothesisEvidence>&) { return short_flags; });
  ASSERT_FALSE(bad_gpu.ok());
  EXPECT_THAT(bad_gpu.message(), ::testing::HasSubstr("keep flags"));
}

TEST_F(GpuSceneTest, RecordsBeyondTheLimitAreAClearError) {
  auto s = GpuScorer::create(*ctx_, scene_->lib, {}, {}, on({}, GpuRendererOptions::ComposeOn::Device));
  ASSERT_TRUE(s.ok());
  scorer_ = std::move(s).value();
  auto obs = prepare_observed(scene_->frame, 1);
  ComposeParams compose;
  compose.max_record_words = 1024;
  compose.initial_record_words = 64;
  auto r = scorer_->score_scene(*obs, hypotheses(), compose);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.message(), ::testing::HasSubstr("max_record_words"));
  // and the scorer still works afterwards
  EXPECT_TRUE(scorer_->score_scene(*obs, hypotheses(), {}).ok());
}

TEST_F(GpuSceneTest, AutoComposesOnTheHostExactlyWhenTheDeviceIsSoftware) {
  auto s = GpuScorer::create(*ctx_, scene_->lib);
  ASSERT_TRUE(s.ok());
  scorer_ = std::move(s).value();
  auto obs = prepare_observed(scene_->frame, 2);
  ASSERT_TRUE(obs.ok());
  ASSERT_TRUE(scorer_->score_scene(*obs, hypotheses(), {}).ok());
  EXPECT_EQ(scorer_->last_stats().composed_on_host, ctx_->info().type == VK_PHYSICAL_DEVICE_TYPE_CPU);
  ASSERT_TRUE(scorer_->score(*obs, hypotheses()).ok());  // evidence alone composes nothing
  EXPECT_FALSE(scorer_->last_stats().composed_on_host);
}

/// scorer_'s cells for `hyps` on `obs` against build_cells on its renderer's tiles.
void expect_reference_cells(GpuScorer& scorer, const ObservedFrame& obs, const std::vector<Hypothesis>& hyps,
                            const RenderModelLibrary& lib) {
  auto gpu = scorer.score_scene(obs, hyps, {});
  ASSERT_TRUE(gpu.ok()) << gpu.message();
  auto tiles = scorer.renderer().render_tiles(obs.camera, hyps);
  ASSERT_TRUE(tiles.ok());
  auto ref = build_cells(obs, *tiles, hyps, lib, {}, {});
  ASSERT_TRUE(ref.ok()) << ref.message();
  ASSERT_EQ(gpu->cells.cells.size(), ref->cells.size());
  ASSERT_GT(ref->cells.size(), 100u);
  for (size_t c = 0; c < ref->cells.size(); ++c) {
    EXPECT_EQ(gpu->cells.cells[c].pixels, ref->cells[c].pixels) << "cell " << c;
    EXPECT_EQ(gpu->cells.cells[c].count, ref->cells[c].count) << "cell " << c;
  }
  EXPECT_TRUE(gpu->cells.entries == ref->entries);
}

// The host composition keeps its copies of the tiles between requests: a request after a larger one, with its
// hypotheses in another order (the one out of view first, where an object's tile was before), gives the cells of
// the CPU reference on its own tiles.
TEST_F(GpuSceneTest, HostCompositionAfterALargerRequestGivesTheCellsOfItsOwnTiles) {
  auto s = GpuScorer::create(*ctx_, scene_->lib, {}, {}, on({}, GpuRendererOptions::ComposeOn::Host));
  ASSERT_TRUE(s.ok()) << s.message();
  scorer_ = std::move(s).value();
  auto obs = prepare_observed(scene_->frame, 1);
  ASSERT_TRUE(obs.ok());
  const std::vector<Hypothesis> first = hypotheses();
  ASSERT_TRUE(scorer_->score_scene(*obs, first, {}).ok());
  std::vector<Hypothesis> second(first.rbegin(), first.rend());
  second.resize(second.size() / 2 + 1);
  ASSERT_EQ(second.front().T_cam_model.t.x(), first.back().T_cam_model.t.x());  // the one out of view
  expect_reference_cells(*scorer_, *obs, second, scene_->lib);
  EXPECT_TRUE(scorer_->last_stats().composed_on_host);
}

// The warm-up (one small request of each kind) leaves nothing that a request sees: the cells after it are the
// CPU reference's, either way of composing them; with no model it does nothing.
TEST_F(GpuSceneTest, AfterTheWarmUpTheCellsAreTheCpuReferences) {
  for (auto where : {GpuRendererOptions::ComposeOn::Host, GpuRendererOptions::ComposeOn::Device}) {
    auto s = GpuScorer::create(*ctx_, scene_->lib, {}, {}, on({}, where));
    ASSERT_TRUE(s.ok()) << s.message();
    scorer_ = std::move(s).value();
    Status warm = scorer_->warm_up();
    ASSERT_TRUE(warm.ok()) << warm.message();
    auto obs = prepare_observed(scene_->frame, 1);
    ASSERT_TRUE(obs.ok());
    expect_reference_cells(*scorer_, *obs, hypotheses(), scene_->lib);
  }
  const RenderModelLibrary none;
  auto empty = GpuScorer::create(*ctx_, none);
  ASSERT_TRUE(empty.ok()) << empty.message();
  Status warm = (*empty)->warm_up();
  EXPECT_TRUE(warm.ok()) << warm.message();
}

TEST_F(GpuSceneTest, GpuAndCpuBackendsFindTheSameBestScene) {
  const VerifyParams params;
  auto gpu = make_gpu_backend(*ctx_, scene_->lib, {}, params.evidence);
  ASSERT_TRUE(gpu.ok()) << gpu.message();
  auto cpu = make_cpu_backend(scene_->lib, {}, params.evidence);
  const auto hyps = hypotheses();
  auto a = verify_scene(**gpu, scene_->lib, scene_->frame, hyps, params, {}, {});
  auto b = verify_scene(*cpu, scene_->lib, scene_->frame, hyps, params, {}, {});
  ASSERT_TRUE(a.ok()) << a.message();
  ASSERT_TRUE(b.ok()) << b.message();
  std::vector<uint8_t> gt(hyps.size(), 0);
  for (size_t i = 0; i < scene_->gt.size(); ++i) gt[i] = 1;
  EXPECT_EQ(a->search.in, gt);
  EXPECT_EQ(b->search.in, gt);
  EXPECT_GT(a->search.score, 0);
  gpu->reset();
}

}  // namespace
}  // namespace hvs
