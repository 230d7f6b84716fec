// The pictures of a verification and of a recognition (pipeline/pictures.hpp) against approved goldens
// (tests/support/golden.hpp): the demo's overlay and depth-error map of `hvs verify`, and the overlay of its
// recognition, drawn with the CPU reference renderer. And the comparison itself: one contour pixel changed is
// a failure that names it, and approving makes the check pass.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>

#include "core/bop.hpp"
#include "pipeline/dataset_models.hpp"
#include "pipeline/engine.hpp"
#include "pipeline/pictures.hpp"
#include "pipeline/recognize.hpp"
#include "tests/support/golden.hpp"
#include "verify/verifier.hpp"
#include "verify/sites.hpp"

namespace hvs::pipeline {
namespace {

using ::testing::HasSubstr;
const std::string kDemo = std::string(HVS_SOURCE_DIR) + "/assets/demo";

/// The demo's frame and models (verification's form) and a CPU engine.
struct Demo {
  Frame frame;
  std::vector<Hypothesis> hyps;
  std::unique_ptr<RecognitionModels> models;
  std::unique_ptr<Engine> engine;
  static Demo load() {
    Demo d;
    auto ds = open_bop_dataset(kDemo);
    EXPECT_TRUE(ds.ok());
    auto frame = load_bop_frame(*ds, 1, 1);
    EXPECT_TRUE(frame.ok());
    d.frame = std::move(*frame);
    auto rows = read_bop_results(kDemo + "/hypotheses.csv");
    EXPECT_TRUE(rows.ok());
    for (const BopResultRow& r : rows->rows) d.hyps.push_back(r.hypothesis);
    LoadedModels loaded = load_dataset_models(*ds, dataset_model_ids(*ds));
    auto prepared = prepare_recognition_models(std::move(loaded.models), RecognizeParams{});
    EXPECT_TRUE(prepared.ok());
    d.models = std::move(*prepared);
    auto engine = make_engine(Backend::Cpu, "", d.models->library, VerifyParams{});
    EXPECT_TRUE(engine.ok());
    d.engine = std::make_unique<Engine>(std::move(*engine));
    return d;
  }
};

TEST(PipelinePictures, TheDemoVerificationPicturesEqualTheirGoldens) {
  Demo d = Demo::load();
  auto sv = verify_scene(*d.engine->backend, d.models->library, d.frame, d.hyps, VerifyParams{}, SceneParams{},
                         SearchParams{});
  ASSERT_TRUE(sv.ok()) << sv.message();
  auto pictures = verification_pictures(*d.engine->renderer, d.frame, d.hyps, sv->results, VerifyParams{});
  ASSERT_TRUE(pictures.ok()) << pictures.message();
  EXPECT_EQ(pictures->overlay.width, 640);
  const test::GoldenCheck overlay = test::check_golden(pictures->overlay, "demo_verify_overlay");
  EXPECT_TRUE(overlay.ok) << overlay.message;
  const test::GoldenCheck depth = test::check_golden(pictures->depth_error, "demo_verify_depth_error");
  EXPECT_TRUE(depth.ok) << depth.message;
}

TEST(PipelinePictures, TheDemoRecognitionOverlayEqualsItsGolden) {
  Demo d = Demo::load();
  auto ds = open_bop_dataset(kDemo);
  auto before = read_depth_png(kDemo + "/test/000001/depth_before/000001.png", 1.0);
  ASSERT_TRUE(before.ok());
  RecognizeInput in;
  in.frame = &d.frame;
  in.before = &*before;
  in.before_name = "before";
  RecognizedImage im;
  ASSERT_TRUE(recognize_image(im, in, *d.engine, d.models->library, d.models->match, RecognizeSettings{}).ok());
  std::vector<double> scores;
  for (const CandidateRecord& c : im.candidates) scores.push_back(c.score);
  std::vector<std::vector<int>> segments;
  for (const match::Segment& s : im.segments) segments.push_back(s.pixels);
  auto overlay = recognition_overlay(*d.engine->renderer, d.frame, im.hypotheses, im.results, scores, segments,
                                     VerifyParams{}.min_site_ncc);
  ASSERT_TRUE(overlay.ok()) << overlay.message();
  const test::GoldenCheck c = test::check_golden(*overlay, "demo_recognize_overlay");
  EXPECT_TRUE(c.ok) << c.message;
}

TEST(PipelinePictures, OneContourPixelChangedFailsAndApprovingAcceptsIt) {
  if (test::approving()) GTEST_SKIP() << "approving the goldens";
  auto golden = read_color_image(test::golden_dir() + "/demo_verify_overlay.png");
  ASSERT_TRUE(golden.ok()) << golden.message();
  // A pixel of an accepted object's contour (drawn in kAccepted, RGB 60, 220, 60), one step darker.
  ColorImage changed = *golden;
  int cu = -1, cv = -1;
  for (int v = 0; v < changed.height && cu < 0; ++v)
    for (int u = 0; u < changed.width; ++u)
      if (changed.at(u, v) == Rgb8{60, 220, 60}) {
        cu = u, cv = v;
        break;
      }
  ASSERT_GE(cu, 0) << "no contour pixel in the golden overlay";
  changed.at(cu, cv).g = 219;
  // The check against the real golden fails on exactly that pixel ...
  test::GoldenCheck c = test::check_golden(changed, "demo_verify_overlay");
  EXPECT_FALSE(c.ok);
  EXPECT_EQ(c.differing, 1);
  EXPECT_EQ(c.first_u, cu);
  EXPECT_EQ(c.first_v, cv);
  EXPECT_THAT(c.message, HasSubstr("1 pixel(s) differ"));
  EXPECT_THAT(c.message, HasSubstr("scripts/approve_goldens.sh"));
  // ... and in a scratch golden folder, approving the changed picture makes the same check pass.
  const std::string scratch = std::string(HVS_BINARY_DIR) + "/test-artifacts/golden-approve-check";
  std::filesystem::create_directories(scratch);
  (void)write_color_png(scratch + "/overlay.png", *golden);
  setenv("HVS_GOLDEN_DIR", scratch.c_str(), 1);
  EXPECT_FALSE(test::check_golden(changed, "overlay").ok);
  setenv("HVS_APPROVE_GOLDENS", "1", 1);
  EXPECT_TRUE(test::check_golden(changed, "overlay").ok);
  unsetenv("HVS_APPROVE_GOLDENS");
  EXPECT_TRUE(test::check_golden(changed, "overlay").ok);
  unsetenv("HVS_GOLDEN_DIR");
  std::filesystem::remove_all(scratch);
}

}  // namespace
}  // namespace hvs::pipeline
