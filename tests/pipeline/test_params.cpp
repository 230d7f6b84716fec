// The settings document (pipeline/params_json.hpp): the defaults go out and back unchanged, a part of a document
// changes only that part, and every kind of mistake is refused naming the field.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "pipeline/params_json.hpp"

namespace hvs::pipeline {
namespace {

using ::testing::HasSubstr;
using nlohmann::json;

TEST(PipelineParams, TheDefaultsGoOutAndComeBackUnchanged) {
  const RecognizeSettings defaults;
  const json doc = settings_json(defaults);
  for (const char* part : {"verify", "scene", "search", "recognize"}) EXPECT_TRUE(doc.contains(part)) << part;
  EXPECT_EQ(doc["verify"]["min_inlier_fraction"], 0.75);
  EXPECT_EQ(doc["verify"]["evidence"]["depth_inlier_m"], 0.005);  // a float, written as its shortest decimal
  EXPECT_EQ(doc["search"]["method"], "exhaustive");
  EXPECT_TRUE(doc["scene"]["support"].is_null());
  EXPECT_EQ(doc["recognize"]["cluster"]["tolerance_m"], 0.01);
  RecognizeSettings back;
  back.verify.min_inlier_fraction = 0.1;  // overwritten by the document
  ASSERT_TRUE(apply_settings_json(doc, back).ok());
  EXPECT_EQ(settings_json(back), doc);
  EXPECT_EQ(back.verify.evidence.depth_inlier_m, defaults.verify.evidence.depth_inlier_m);
}

TEST(PipelineParams, APartialDocumentChangesOnlyItsFields) {
  RecognizeSettings s;
  const json doc = json::parse(R"({"verify": {"min_inlier_fraction": 0.9, "cascade": {"coarse_backend": "device"}},
                                   "scene": {"support": {"normal": [0, -2, 0], "d": 1.0}},
                                   "search": {"method": "greedy"},
                                   "recognize": {"cluster": {"min_points": 200}, "explain_rounds": 1}})");
  ASSERT_TRUE(apply_settings_json(doc, s).ok());
  EXPECT_EQ(s.verify.min_inlier_fraction, 0.9);
  EXPECT_EQ(s.verify.max_conflict_fraction, VerifyParams{}.max_conflict_fraction);
  EXPECT_EQ(s.verify.cascade.coarse_backend, CoarseBackend::Device);
  EXPECT_EQ(s.verify.cascade.first_samples, CascadeParams{}.first_samples);
  ASSERT_TRUE(s.scene.support.has_value());
  EXPECT_NEAR(s.scene.support->normal.y(), -1.0, 1e-12);  // normalised, d with it
  EXPECT_NEAR(s.scene.support->d, 0.5, 1e-12);
  EXPECT_EQ(s.search.method, SearchMethod::Greedy);
  EXPECT_EQ(s.recognize.cluster.min_points, 200u);
  EXPECT_EQ(s.recognize.cluster.tolerance_m, RecognizeParams{}.cluster.tolerance_m);
  EXPECT_EQ(s.recognize.explain_rounds, 1);
}

TEST(PipelineParams, MistakesAreRefusedNamingTheFieldAndChangeNothing) {
  struct Case {
    const char* doc;
    const char* message;
  };
  const Case cases[] = {
      {R"({"verify": {"min_inlier_fractoin": 0.9}})", "verify.min_inlier_fractoin: unknown field"},
      {R"({"recognise": {}})", "recognise: unknown field"},
      {R"({"verify": {"min_inlier_fraction": "high"}})", "verify.min_inlier_fraction: expected a number"},
      {R"({"verify": {"evidence": {"ncc_window": 15.5}}})", "verify.evidence.ncc_window: expected an integer"},
      {R"({"verify": {"min_visible_px": -3}})", "verify.min_visible_px: out of range"},
      {R"({"scene": {"candidates_must_pass": 1}})", "scene.candidates_must_pass: expected true or false"},
      {R"({"search": {"method": "annealing"}})", "search.method: "},
      {R"({"recognize": {"cluster": 3}})", "recognize.cluster: expected an object"},
      {R"({"scene": {"support": {"normal": [0, 0, 0], "d": 1}}})", "scene.support: the normal must be"},
      {R"({"verify": {"min_inlier_fraction": 1.5}})", "min_inlier_fraction"},  // validate(): out of [0, 1]
      {R"({"recognize": {"cluster": {"tolerance_m": -1}}})", "recognize: cluster: "},
      {R"({"scene": {"collision_test": "mesh"}})", "scene.collision_test: expected \"solid\" or \"shrunk_box\""},
      {R"({"verify": {"cascade": {"coarse_backend": "gpu"}}})",
       "verify.cascade.coarse_backend: expected \"auto\", \"device\" or \"cpu\""},
      {R"({"scene": {"max_interpenetration_m": -0.001}})", "max_interpenetration_m must be finite and >= 0"},
      {R"({"scene": {"thin_part_fraction": 0}})", "thin_part_fraction must be in (0, 1]"},
      {R"({"verify": {"evidence": {"holes": {"projector_baseline_m": -1}}}})", "holes: DepthHoleRules: projector_baseline_m must be finite and >= 0"},
      {R"({"hvs_params_version": 2})", "hvs_params_version: only version 1 is known"},
      {R"([1, 2])", "expected a JSON object"},
  };
  for (const Case& c : cases) {
    RecognizeSettings s;
    const json before = settings_json(s);
    Status st = apply_settings_json(json::parse(c.doc), s);
    ASSERT_FALSE(st.ok()) << c.doc;
    EXPECT_EQ(st.error().code, ErrorCode::InvalidArgument);
    EXPECT_THAT(st.message(), HasSubstr(c.message)) << c.doc;
    EXPECT_EQ(settings_json(s), before) << c.doc;
  }
}

}  // namespace
}  // namespace hvs::pipeline
