#pragma once
// Recognition without hypotheses, one frame at a time (recognize_image): segments (change detection against a
// "before" frame, else a known world rendered at the camera pose, else what stands on the dominant support
// plane), candidates for every (segment, model) by multi-start ICP with point-pair features where ICP fits
// nothing, the scene search of verify_scene over all of them, and explaining away: what the accepted objects
// leave of their segments becomes new segments with their own candidates, and the search runs again.
// The command line (`hvs recognize`), the service (`Recognize`, `RecognizeStream`) and queue workers call this.
#include <Eigen/Core>

#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "core/bop.hpp"
#include "core/frame.hpp"
#include "core/model.hpp"
#include "core/pose.hpp"
#include "match/candidates.hpp"
#include "match/change_detection.hpp"
#include "match/cluster.hpp"
#include "match/plane.hpp"
#include "match/polish.hpp"
#include "match/ppf.hpp"
#include "match/segment.hpp"
#include "match/world_segmentation.hpp"
#include "pipeline/engine.hpp"
#include "pipeline/report.hpp"
#include "render/render_model.hpp"
#include "render/renderer.hpp"
#include "verify/search.hpp"
#include "verify/verifier.hpp"

namespace hvs::pipeline {

constexpr int kWorldModelId = 1 << 30;  // the known world in the render library; never a BOP obj_id

/// Every number of the pipeline (the report lists them).
struct RecognizeParams {
  match::ChangeParams change;
  match::WorldDepthParams world;
  PlaneParams plane = [] {
    PlaneParams p;
    p.distance_threshold_m = 0.01;
    return p;
  }();
  int plane_stride_px = 2;            ///< the plane is fitted on every n-th pixel in u and v
  match::AboveParams above{0.008, 0.35};  ///< plane path: points 8 mm to 35 cm above the plane
  match::ClusterParams cluster = [] {
    match::ClusterParams c;
    c.tolerance_m = 0.01;
    c.min_points = 150;
    return c;
  }();
  size_t min_segment_points = 150;    ///< smaller segments get no candidates
  double max_extent_slack_m = 0.01;   ///< a segment reaching farther than diameter + this from its centroid is
                                      ///< not one instance of the model
  double min_extent_fraction = 0.15;  ///< ... nor one that reaches less than this x diameter
  match::CandidateModelParams candidate_model;  ///< the generators' model sample (4 mm)
  double polish_voxel_m = 0.0025;               ///< the polish's denser one: 4 mm leaves a millimetre of bias
  double polish_segment_voxel_m = 0.0025;       ///< the segment sample the polish pairs with [m]
  int polish_extra = 2;                         ///< candidates polished per pair: top_k + this
  int threads = 0;                              ///< (segment, model) pairs in parallel; 0: one per core
  int explain_rounds = 2;                       ///< times the unexplained rest of segments is tried again
  double explain_distance_m = 0.01;             ///< a point within this of an accepted object is explained [m]
  double twins_above_score = 0.8;              ///< candidates with fitness x coverage above this get their
                                                ///< symmetric twins (match::symmetric_twins)
  double ppf_below_score = 0.7;                 ///< point-pair features run on a segment where no model's best
                                                ///< ICP candidate has fitness x model coverage above this
  /// w_clutter of the scene search (verify/scene.hpp) when the image has a support plane: observed points
  /// within 1 cm of an accepted object's box that it leaves unexplained cost as much as an explained pixel
  /// earns (the plane's own points never count). A smaller object that fits one face of a larger one leaves
  /// the rest of it as clutter: YCB-V frame 2's gelatin box on the potted-meat can. Without a plane the table
  /// around every object would count, so the weight is then 0 (SceneParams' default).
  double clutter_weight = 1.0;
  match::CandidateParams candidates = [] {
    match::CandidateParams c;
    c.refine_best = 6;  // a box seen from above fits equally well turned by 180 degrees: keep both and more
    c.top_k = 4;
    return c;
  }();
  /// Point-pair features with Drost et al.'s sampling for the model, the segment and the distance bins (0.05 x
  /// diameter; the library default is 0.04). YCB-V frame 1: PPF voting 2.4x faster, the same objects.
  match::PpfParams ppf = [] {
    match::PpfParams q;
    q.model_voxel_fraction = 0.05;
    q.scene_voxel_fraction = 0.05;
    q.distance_step_fraction = 0.05;
    return q;
  }();
  match::PolishParams polish;

  /// Names the first bad field ("cluster.tolerance_m: ..."): every nested struct's own validate(), and the
  /// numbers above in their ranges (distances finite and > 0, fractions in [0, 1], counts >= 0).
  Status validate() const;
};

/// Everything a recognition is run with: its own numbers and the verification's.
struct RecognizeSettings {
  RecognizeParams recognize;
  VerifyParams verify;
  SceneParams scene;  ///< the support plane and clutter weight are set per frame (RecognizeParams::clutter_weight)
  SearchParams search = [] {
    SearchParams s;
    s.method = SearchMethod::Exhaustive;
    return s;
  }();
  Status validate() const;  ///< each part's, the field named ("recognize.cluster.tolerance_m: ...")
};

struct CandidateRecord {
  int id = 0;       ///< index in the image's candidates = `line` of its verification entry
  int segment = 0;
  match::Candidate c;
  bool accepted = false;
  double score = 0;  ///< results.csv score (share of its measured pixels it alone explains), members only
};

struct SkippedPair {
  int segment = 0, obj_id = 0;
  std::string reason;
};

struct RecognizedImage {
  int scene_id = 0, im_id = 0;
  bool done = false;
  double clutter_weight = 0;  ///< w_clutter of the image's scene search (RecognizeParams::clutter_weight with a plane)
  std::string error;
  std::string method = "none";  ///< change_detection | world | plane
  std::string source;           ///< the before frame or the world file used
  std::optional<Plane> plane;
  std::string plane_source;     ///< before | observed
  size_t plane_inliers = 0;
  std::vector<match::Segment> segments;
  std::vector<Eigen::Vector3d> centroids;
  std::vector<int> parents;  ///< per segment: the segment it was left over from when explaining away, else -1
  std::vector<bool> explained;  ///< per segment: its unexplained rest has been made into new segments
  std::vector<CandidateRecord> candidates;
  std::vector<SkippedPair> skipped;
  std::vector<std::string> warnings;  ///< per (segment, model) generator failures
  ImageRecord verification;           ///< the verify_scene results, `line` = candidate id
  std::vector<Hypothesis> hypotheses;        ///< the candidates as verified (index = candidate id)
  std::vector<HypothesisResult> results;     ///< the last round's verification, ranked
  std::vector<BopResultRow> rows;            ///< the recognised objects (members of the best scene), BOP19
  double load_s = 0, segment_s = 0, candidates_s = 0, verify_s = 0, overlay_s = 0, time_s = -1;
  std::vector<std::string> outputs;
};

/// What one frame brings besides its pixels.
struct RecognizeInput {
  const Frame* frame = nullptr;
  std::optional<Pose> T_cam_world;     ///< the camera's pose in the world frame (the known world is drawn there)
  const DepthImage* before = nullptr;  ///< the scene before the objects came, for change detection; or null
  std::string before_name;             ///< how errors and reports name it (a file, "before frame")
  int world_model_id = -1;             ///< the known world in the engine's render library; -1 = none
  std::string world_name;              ///< how errors and reports name it
  std::set<int> model_ids;             ///< look for these obj_ids only; empty = every prepared model
};

/// A model prepared for the generators; its PPF table is built on first use (under `ppf_mutex`).
struct MatchModel {
  const Model* model = nullptr;
  match::CandidateModel icp;
  match::CandidateModel dense;  ///< the same model sampled more densely, for the polish
  std::optional<match::PpfModel> ppf;
  std::string ppf_error;  ///< why there is no PPF table
  bool ppf_tried = false;
};

/// Mean of the points (double precision).
Eigen::Vector3d centroid_of(const std::vector<Eigen::Vector3f>& pts);

/// The point-pair feature table of every model, built at once on `threads` threads (0: one per core), so that
/// no image pays for them (a model whose table fails keeps the reason in ppf_error; its pairs go without PPF).
void build_ppf_tables(std::map<int, MatchModel>& models, const RecognizeParams& p);

/// The generators' form of each model (samples, lookup tables, PPF tables, on all cores), by Model::id. The
/// models must outlive the result (MatchModel::model points to them). A model that cannot be prepared is left
/// out, its reason in `problems` (obj_id -> message).
std::map<int, MatchModel> prepare_match_models(const std::vector<const Model*>& models, const RecognizeParams& p,
                                               std::map<int, std::string>* problems = nullptr);

/// Models ready for recognize_image: as loaded (what the generators sample), their verifier's form (automatic
/// correlation sites) in a render library, and the generators' form. Held by pointer: `match` points into `models`.
struct RecognitionModels {
  std::map<int, Model> models;
  RenderModelLibrary library;
  std::map<int, MatchModel> match;
  std::map<int, std::string> problems;  ///< obj_id -> why that model was left out
};
/// Errors only when the site selection's settings are bad; a model that fails alone is left out (`problems`).
Result<std::unique_ptr<RecognitionModels>> prepare_recognition_models(std::map<int, Model> models,
                                                                      const RecognizeParams& p);

/// The whole recognition of one frame: segments (the first method whose input is there), candidates, the scene
/// search and explaining-away rounds. `engine` is built over `library`, which holds the verifier's form of every
/// model in `models` (prepare_models_for_verification) and the world when in.world_model_id >= 0. `out` holds as
/// much as was done, also on error (scene_id, im_id and load_s are the caller's). Errors carry a code:
/// InvalidArgument (a before frame of another size, no support plane, bad settings), DeviceLost, Internal.
Status recognize_image(RecognizedImage& out, const RecognizeInput& in, Engine& engine,
                       const RenderModelLibrary& library, std::map<int, MatchModel>& models,
                       const RecognizeSettings& settings);

/// report.json: one image's entry (segmentation, segments, candidates, skipped pairs, objects, scene,
/// verification, timing) and the recognition's numbers (`recognize_params`).
nlohmann::json recognized_image_json(const RecognizedImage& image);
nlohmann::json recognize_params_json(const RecognizeParams& params);
const char* generator_name(match::Generator g);  ///< "icp", "ppf"

/// Step 1: the segments of one image, by the first method whose input is there. Errors name the input.
Status segment_image(RecognizedImage& im, const RecognizeInput& in, Renderer& renderer, const RecognizeParams& p);

/// Step 2: candidates for every (segment, model) that fits, on `threads` threads (0: one per core); the pairs'
/// candidates are appended in (segment, model) order whatever the threads do. `only`: these obj_ids (empty: all).
void generate_candidates(RecognizedImage& im, std::map<int, MatchModel>& models, const RecognizeParams& p,
                         size_t first_segment = 0, const std::set<int>& only = {});

/// Explaining away: the points of each segment that no accepted object explains (none of the object's model
/// sample points within explain_distance_m), clustered again; clusters of at least min_segment_points become new
/// segments (appended, with their centroids), each remembering the segment it came from.
Status add_unexplained_segments(RecognizedImage& im, const std::vector<HypothesisResult>& results,
                                const std::map<int, MatchModel>& models, int width, const RecognizeParams& p);

}  // namespace hvs::pipeline
