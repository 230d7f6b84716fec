// report.json's entries of a recognition (README.md, "hvs recognize"): one image, and the recognition's numbers.
#include <cmath>

#include "pipeline/recognize.hpp"

namespace hvs::pipeline {
namespace {

using nlohmann::json;

json rect_json(const Rect& r) {
  return {{"u0", r.u0}, {"v0", r.v0}, {"width", r.width}, {"height", r.height}};
}

json num(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

}  // namespace

const char* generator_name(match::Generator g) {
  return g == match::Generator::PointPairFeatures ? "ppf" : "icp";
}

json recognized_image_json(const RecognizedImage& im) {
  json j = {{"scene_id", im.scene_id}, {"im_id", im.im_id}, {"status", im.done ? "recognized" : "failed"}};
  if (!im.error.empty()) j["error"] = im.error;
  json seg = {{"method", im.method}};
  if (!im.source.empty()) seg["source"] = im.source;
  if (im.plane)
    seg["support_plane"] = {{"normal", {im.plane->normal.x(), im.plane->normal.y(), im.plane->normal.z()}},
                            {"d_m", im.plane->d},
                            {"fitted_on", im.plane_source},
                            {"inliers", im.plane_inliers}};
  else
    seg["support_plane"] = nullptr;
  j["segmentation"] = seg;
  json segments = json::array();
  for (size_t s = 0; s < im.segments.size(); ++s) {
    const match::Segment& g = im.segments[s];
    const Eigen::Vector3d& c = im.centroids[s];
    segments.push_back({{"id", s},
                        {"pixels", g.pixels.size()},
                        {"points", g.points.size()},
                        {"rect", rect_json(g.rect)},
                        {"centroid_mm", {1e3 * c.x(), 1e3 * c.y(), 1e3 * c.z()}},
                        {"left_over_from", s < im.parents.size() && im.parents[s] >= 0 ? json(im.parents[s]) : json(nullptr)}});
  }
  j["segments"] = segments;
  json cands = json::array();
  for (const CandidateRecord& r : im.candidates) {
    json c = {{"id", r.id},
              {"segment", r.segment},
              {"obj_id", r.c.model_id},
              {"generator", generator_name(r.c.generator)},
              {"fitness", num(r.c.fitness)},
              {"rmse_mm", num(1e3 * r.c.inlier_rmse)},
              {"model_coverage", num(r.c.model_coverage)},
              {"iterations", r.c.iterations},
              {"converged", r.c.converged},
              {"accepted", r.accepted}};
    c.update(pose_json(r.c.T_cam_model));
    cands.push_back(c);
  }
  j["candidates"] = cands;
  json skipped = json::array();
  for (const SkippedPair& k : im.skipped)
    skipped.push_back({{"segment", k.segment}, {"obj_id", k.obj_id}, {"reason", k.reason}});
  j["skipped_pairs"] = skipped;
  j["warnings"] = im.warnings;
  json objects = json::array();
  for (const CandidateRecord& r : im.candidates)
    if (r.accepted) {
      json o = {{"candidate", r.id}, {"segment", r.segment}, {"obj_id", r.c.model_id}, {"score", num(r.score)}};
      o.update(pose_json(r.c.T_cam_model));
      objects.push_back(o);
    }
  j["objects"] = objects;
  if (im.verification.scene)
    j["scene"] = {{"score", num(im.verification.scene->score)},
                  {"members", im.verification.scene->members},
                  {"clutter_weight", im.clutter_weight}};
  if (im.done) j["verification"] = image_json(im.verification);
  j["time_s"] = num(im.time_s);
  j["timing"] = {{"load_s", num(im.load_s)},     {"segment_s", num(im.segment_s)},
                 {"candidates_s", num(im.candidates_s)}, {"verify_s", num(im.verify_s)},
                 {"overlay_s", num(im.overlay_s)}};
  if (!im.outputs.empty()) j["outputs"] = im.outputs;
  return j;
}

json recognize_params_json(const RecognizeParams& p) {
  const auto& c = p.candidates;
  return {{"change_detection",
           {{"abs_threshold_m", p.change.abs_threshold_m},
            {"rel_threshold_per_m", p.change.rel_threshold_per_m},
            {"min_changed_neighbours", p.change.min_changed_neighbours},
            {"window_px", p.change.window_px},
            {"opening_radius_px", p.change.opening_radius_px},
            {"min_segment_px", p.change.min_segment_px}}},
          {"world",
           {{"abs_threshold_m", p.world.abs_threshold_m},
            {"rel_threshold_per_m", p.world.rel_threshold_per_m},
            {"opening_radius_px", p.world.opening_radius_px},
            {"min_segment_px", p.world.min_segment_px}}},
          {"plane",
           {{"distance_threshold_m", p.plane.distance_threshold_m},
            {"max_iterations", p.plane.max_iterations},
            {"min_inliers", p.plane.min_inliers},
            {"stride_px", p.plane_stride_px},
            {"min_height_m", p.above.min_height_m},
            {"max_height_m", p.above.max_height_m}}},
          {"cluster", {{"tolerance_m", p.cluster.tolerance_m}, {"min_points", p.cluster.min_points}}},
          {"min_segment_points", p.min_segment_points},
          {"max_extent_slack_m", p.max_extent_slack_m},
          {"min_extent_fraction", p.min_extent_fraction},
          {"polish",
           {{"model_voxel_m", p.polish_voxel_m},
            {"segment_voxel_m", p.polish_segment_voxel_m},
            {"candidates_polished_per_pair", c.top_k + p.polish_extra},
            {"max_pair_m", p.polish.max_pair_m},
            {"max_iterations", p.polish.max_iterations},
            {"min_view_cos", p.polish.min_view_cos},
            {"max_move_m", p.polish.max_move_m}}},
          {"candidates",
           {{"model_voxel_m", p.candidate_model.voxel_m},
            {"rotations_about_normal", c.rotations_about_normal},
            {"coarse_iterations", c.coarse_iterations},
            {"refine_best", c.refine_best},
            {"top_k", c.top_k},
            {"coarse_max_correspondence_m", c.coarse_max_correspondence_m},
            {"fine_max_correspondence_m", c.fine_max_correspondence_m},
            {"fine_max_iterations", c.fine_max_iterations},
            {"fine_stall_iterations", c.fine_stall_iterations},
            {"coverage_occlusion_cells", c.coverage_occlusion_cells},
            {"segment_voxel_m", c.segment_voxel_m},
            {"coarse_segment_voxel_m", c.coarse_segment_voxel_m},
            {"fine_rotation_epsilon_rad", c.fine_rotation_epsilon_rad},
            {"fine_translation_epsilon_m", c.fine_translation_epsilon_m}}},
          {"ppf_below_score", p.ppf_below_score},
          {"explain_rounds", p.explain_rounds},
          {"explain_distance_m", p.explain_distance_m},
          {"twins_above_score", p.twins_above_score},
          {"clutter_weight", p.clutter_weight},
          {"threads", p.threads}};
}


}  // namespace hvs::pipeline
