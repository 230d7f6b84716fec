#pragma once
// The recognition pipeline behind `hvs recognize` (app/cmd_recognize.cpp), one image at a time: segments (change
// detection against a "before" frame, else a known world rendered at the camera pose, else what stands on the
// dominant support plane), candidates for every (segment, model) by multi-start ICP with point-pair features
// where ICP fits nothing, and the explaining-away step that makes the unexplained rest of segments into new
// segments after a verification. The command runs the verification and writes the results.
#include <Eigen/Core>

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/report.hpp"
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
#include "render/renderer.hpp"
#include "verify/verifier.hpp"

namespace hvs::pipeline {

constexpr int kWorldModelId = 1 << 30;  // the known world in the render library; never a BOP obj_id

/// Every number of the pipeline (the report lists them).
struct RecognizeParams {
  match::ChangeParams change;
  match::WorldDepthParams world;
  match::PlaneParams plane = [] {
    match::PlaneParams p;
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
  std::optional<match::Plane> plane;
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
  double load_s = 0, segment_s = 0, candidates_s = 0, verify_s = 0, overlay_s = 0, time_s = -1;
  std::vector<std::string> outputs;
};

struct WorldInput {
  std::string path;
  bool loaded = false;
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

/// Step 1: the segments of one image, by the first method whose input is there. Errors name the file.
Status segment_image(RecognizedImage& im, const Frame& frame, const std::optional<Pose>& T_cam_world,
                     const std::string& before_path, double depth_scale, const WorldInput& world, Renderer& renderer,
                     const RecognizeParams& p);

/// Step 2: candidates for every (segment, model) that fits, on `threads` threads (0: one per core); the pairs'
/// candidates are appended in (segment, model) order whatever the threads do.
void generate_candidates(RecognizedImage& im, std::map<int, MatchModel>& models, const RecognizeParams& p,
                         size_t first_segment = 0);

/// Explaining away: the points of each segment that no accepted object explains (none of the object's model
/// sample points within explain_distance_m), clustered again; clusters of at least min_segment_points become new
/// segments (appended, with their centroids), each remembering the segment it came from.
Status add_unexplained_segments(RecognizedImage& im, const std::vector<HypothesisResult>& results,
                                const std::map<int, MatchModel>& models, int width, const RecognizeParams& p);

}  // namespace hvs::pipeline
