#include "pipeline/report.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>

namespace hvs::pipeline {
namespace {
using nlohmann::json;

/// Numbers as JSON; NaN and infinities (never expected) become null rather than invalid JSON.
json num(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

/// A float parameter as the decimal it was written as (0.01f, not 0.009999999776).
json f32(float x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.7g", x);
  return std::strtod(buf, nullptr);
}

json evidence_json(const HypothesisEvidence& e) {
  return {{"rendered_px", e.rendered_px},   {"no_depth_px", e.no_depth_px},   {"inlier_px", e.inlier_px},
          {"occluded_px", e.occluded_px},   {"conflict_px", e.conflict_px},   {"hue_px", e.hue_px},
          {"hue_agree_px", e.hue_agree_px}, {"gray_px", e.gray_px},           {"hue_sum", num(e.hue_sum)},
          {"gray_sum", num(e.gray_sum)},    {"score_sum", num(e.score_sum)},  {"visible_px", e.visible_px()},
          {"measured_px", e.measured_px()}};
}

json params_json(const VerifyParams& p) {
  const EvidenceParams& e = p.evidence;
  return {{"evidence",
           {{"depth_inlier_m", f32(e.depth_inlier_m)},
            {"depth_inlier_per_m2", f32(e.depth_inlier_per_m2)},
            {"min_saturation", f32(e.min_saturation)},
            {"hue_agreement_deg", f32(e.hue_agreement_deg)},
            {"ncc_window", e.ncc_window},
            {"site_depth_m", f32(e.site_depth_m)},
            {"max_sites", e.max_sites}}},
          {"min_visible_px", p.min_visible_px},
          {"min_visible_fraction", p.min_visible_fraction},
          {"min_inlier_fraction", p.min_inlier_fraction},
          {"max_conflict_fraction", p.max_conflict_fraction},
          {"min_hue_px", p.min_hue_px},
          {"min_hue_consistency", p.min_hue_consistency},
          {"min_hue_agreement_over_chance", p.min_hue_agreement_over_chance},
          {"min_site_ncc", p.min_site_ncc},
          {"pixel_stride", p.pixel_stride}};
}

json hypothesis_json(const HypothesisRecord& h) {
  json j = {{"line", h.line}, {"obj_id", h.hypothesis.model_id}, {"prior_score", num(h.hypothesis.prior_score)}};
  j.update(pose_json(h.hypothesis.T_cam_model));
  if (!h.result) {
    j["verdict"] = "error";
    j["reason"] = "not_verified";
    j["detail"] = h.error;
    j["accepted"] = false;
    return j;
  }
  const Verdict& v = h.result->verdict;
  const HypothesisEvidence& e = h.result->evidence;
  j["verdict"] = v.accepted ? "accepted" : "rejected";
  j["accepted"] = v.accepted;
  j["reason"] = reason_name(v.reason);
  j["detail"] = v.detail;
  j["score"] = num(v.score);
  j["photometric"] = e.photometric;
  j["inlier_fraction"] = num(v.inlier_fraction);
  j["conflict_fraction"] = num(v.conflict_fraction);
  j["hue_consistency"] = v.hue_consistency >= 0 ? num(v.hue_consistency) : json(nullptr);
  j["hue_agreement"] = v.hue_agreement >= 0 ? num(v.hue_agreement) : json(nullptr);
  j["min_site_ncc"] = v.sites_visible > 0 ? num(v.min_site_ncc) : json(nullptr);
  j["sites_visible"] = v.sites_visible;
  j["evidence"] = evidence_json(e);
  // > 0: rejected by the cascade's coarse level on this pixel grid (verify/cascade.hpp); the evidence is on it.
  j["coarse_stride"] = h.result->coarse_stride;
  json sites = json::array();
  for (const SiteEvidence& s : e.sites) {
    json js = {{"site", s.site}, {"visibility", visibility_name(s.visibility)}, {"u", s.u}, {"v", s.v}};
    if (s.site >= 0 && s.site < static_cast<int>(h.site_names.size()) && !h.site_names[s.site].empty())
      js["name"] = h.site_names[s.site];
    js["ncc"] = s.visible() ? num(s.ncc) : json(nullptr);
    sites.push_back(js);
  }
  j["sites"] = sites;
  if (h.scene_search) {
    j["passed_alone"] = h.result->passed_alone;
    j["in_scene"] = v.accepted;
    j["marginal"] = num(h.result->marginal);  // null: adding it would make the scene inconsistent
    j["group"] = h.result->group;
    j["collides_with_lines"] = h.collides_with_lines;
  }
  return j;
}

json terms_json(const SceneTerms& t) {
  return {{"explained", num(t.explained)}, {"conflict", num(t.conflict)},   {"clutter", num(t.clutter)},
          {"duplicity", num(t.duplicity)}, {"floating", num(t.floating)},   {"consistent", t.consistent}};
}

json scene_json(const SceneRecord& s) {
  json groups = json::array();
  for (size_t g = 0; g < s.groups.size(); ++g) {
    const GroupStats& st = s.group_stats[g];
    groups.push_back({{"lines", s.groups[g]},
                      {"method", search_name(st.method)},
                      {"exact", st.exact},
                      {"evaluations", st.evaluations},
                      {"seconds", num(st.seconds)},
                      {"score", num(st.score)}});
  }
  json collisions = json::array(), depths = json::array();
  for (const Collision& c : s.collisions) {
    collisions.push_back({c.a, c.b});
    depths.push_back(std::isfinite(c.depth_m) ? json(1e3 * c.depth_m) : json(nullptr));
  }
  json j = {{"score", num(s.score)},
            {"terms", terms_json(s.terms)},
            {"members_lines", s.members},
            {"groups", groups},
            {"collisions_lines", collisions},
            {"collision_depths_mm", depths},
            {"search", {{"evaluations", s.evaluations}, {"seconds", num(s.search_s)}}}};
  if (s.support)
    j["support_plane"] = {{"normal", {s.support->normal.x(), s.support->normal.y(), s.support->normal.z()}},
                          {"offset_m", s.support->d}};
  else
    j["support_plane"] = nullptr;
  return j;
}

}  // namespace

json pose_json(const Pose& T) {
  json R = json::array(), t = json::array();
  for (int k = 0; k < 9; ++k) R.push_back(T.R(k / 3, k % 3));
  for (int k = 0; k < 3; ++k) t.push_back(T.t[k] * 1e3);
  return {{"cam_R_m2c", R}, {"cam_t_m2c", t}};
}

json image_json(const ImageRecord& im) {
  json hyps = json::array();
  int accepted = 0;
  for (const HypothesisRecord& h : im.hypotheses) {
    hyps.push_back(hypothesis_json(h));
    accepted += h.result && h.result->verdict.accepted;
  }
  json j = {{"scene_id", im.scene_id},
            {"im_id", im.im_id},
            {"status", im.verified ? "verified" : "skipped"},
            {"n_hypotheses", im.hypotheses.size()},
            {"n_accepted", accepted},
            {"time_s", num(im.time_s)},
            {"timing", {{"load_s", num(im.load_s)}, {"verify_s", num(im.verify_s)}, {"overlay_s", num(im.overlay_s)}}}};
  if (!im.error.empty()) j["error"] = im.error;
  if (!im.outputs.empty()) j["outputs"] = im.outputs;
  if (im.scene) j["scene"] = scene_json(*im.scene);
  j["hypotheses"] = hyps;
  return j;
}

const char* visibility_name(SiteVisibility v) {
  switch (v) {
    case SiteVisibility::Visible: return "visible";
    case SiteVisibility::OutsideFrame: return "outside_frame";
    case SiteVisibility::SelfOccluded: return "self_occluded";
    case SiteVisibility::Occluded: return "occluded";
    case SiteVisibility::NoDepth: return "no_depth";
    case SiteVisibility::Flat: return "flat";
  }
  return "unknown";
}

json error_json(const ReportError& e) {
  json j = {{"file", e.file}, {"message", e.message}};
  if (e.line > 0) j["line"] = e.line;
  if (e.scene_id >= 0) j["scene_id"] = e.scene_id;
  if (e.im_id >= 0) j["im_id"] = e.im_id;
  return j;
}

json verify_params_json(const VerifyParams& p) { return params_json(p); }

json scene_params_json(const SceneParams& sp, const SearchParams& search) {
  return {{"conflict_weight", sp.conflict_weight},
          {"clutter_weight", sp.clutter_weight},
          {"duplicity_weight", sp.duplicity_weight},
          {"floating_weight", sp.floating_weight},
          {"collision_test", collision_test_name(sp.collision_test)},
          {"max_interpenetration_m", sp.max_interpenetration_m},
          {"thin_part_fraction", sp.thin_part_fraction},
          {"box_shrink", sp.box_shrink},
          {"box_margin_m", sp.box_margin_m},
          {"clutter_margin_m", f32(sp.compose.clutter_margin_m)},
          {"max_penetration_m", sp.max_penetration_m},
          {"max_float_m", sp.max_float_m},
          {"max_exhaustive", search.max_exhaustive},
          {"fallback", search_name(search.fallback)},
          {"max_evaluations", search.max_evaluations},
          {"seed", search.seed}};
}

Status write_json(const std::string& path, const json& doc) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return Error{path + ": cannot open the file for writing"};
  out << doc.dump(2) << "\n";
  out.flush();
  if (!out) return Error{path + ": write error"};
  return {};
}

Status write_report(const std::string& path, const RunReport& r) {
  json images = json::array(), errors = json::array();
  int verified = 0, hyps = 0, accepted = 0, rejected = 0, not_verified = 0;
  for (const ImageRecord& im : r.images) {
    images.push_back(image_json(im));
    verified += im.verified;
    for (const HypothesisRecord& h : im.hypotheses) {
      ++hyps;
      if (!h.result) ++not_verified;
      else if (h.result->verdict.accepted) ++accepted;
      else ++rejected;
    }
  }
  for (const ReportError& e : r.errors) errors.push_back(error_json(e));
  json doc = {{"hvs_report_version", 1},
                    {"dataset", r.dataset},
                    {"hypotheses_csv", r.hypotheses_csv},
                    {"results_csv", r.results_csv},
                    {"backend", r.backend},
                    {"device", r.device},
                    {"params", params_json(r.params)},
                    {"search", r.search},
                    {"scene_params", scene_params_json(r.scene_params, r.search_params)},
                    {"summary",
                     {{"images", r.images.size()},
                      {"images_verified", verified},
                      {"images_skipped", static_cast<int>(r.images.size()) - verified},
                      {"csv_rows", r.csv_rows},
                      {"hypotheses", hyps},
                      {"accepted", accepted},
                      {"rejected", rejected},
                      {"not_verified", not_verified},
                      {"errors", r.errors.size()},
                      {"models_s", num(r.models_s)},
                      {"wall_s", num(r.wall_s)}}},
                    {"images", images},
                    {"errors", errors}};
  if (!r.settings.is_null()) doc["settings"] = r.settings;
  return write_json(path, doc);
}

}  // namespace hvs::pipeline
