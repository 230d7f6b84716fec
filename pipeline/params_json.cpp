// The settings document (pipeline/params_json.hpp). Each params struct lists its fields once, in a visit()
// that both the writer and the reader walk, so the two cannot disagree on a name.
#include "pipeline/params_json.hpp"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <set>
#include <type_traits>

#include "core/loader_util.hpp"

namespace hvs::pipeline {
namespace {

using nlohmann::json;

// ---- the fields of every struct (declared first: the visitors below call them by unqualified name) ----------

template <class F> void visit(F& f, DepthHoleRules& p);
template <class F> void visit(F& f, EvidenceParams& p);
template <class F> void visit(F& f, VerifyParams& p);
template <class F> void visit(F& f, ComposeParams& p);
template <class F> void visit(F& f, SceneParams& p);
template <class F> void visit(F& f, SearchParams& p);
template <class F> void visit(F& f, match::ChangeParams& p);
template <class F> void visit(F& f, match::WorldDepthParams& p);
template <class F> void visit(F& f, PlaneParams& p);
template <class F> void visit(F& f, match::AboveParams& p);
template <class F> void visit(F& f, match::ClusterParams& p);
template <class F> void visit(F& f, match::RestingParams& p);
template <class F> void visit(F& f, match::CandidateModelParams& p);
template <class F> void visit(F& f, match::CandidateParams& p);
template <class F> void visit(F& f, match::PpfParams& p);
template <class F> void visit(F& f, match::PolishParams& p);
template <class F> void visit(F& f, RecognizeParams& p);
template <class F> void visit(F& f, RecognizeSettings& p);

/// Plain values (numbers, booleans, enums with a name, the optional support plane) vs. nested structs.
json leaf_json(double v) { return std::isfinite(v) ? json(v) : json(v > 0 ? "inf" : (v < 0 ? "-inf" : "nan")); }

/// Writes every field.
struct Writer {
  json out = json::object();
  template <class T>
  void operator()(const char* name, T& v) {
    if constexpr (std::is_same_v<T, bool>) {
      out[name] = v;
    } else if constexpr (std::is_same_v<T, SearchMethod>) {
      out[name] = search_name(v);
    } else if constexpr (std::is_same_v<T, CollisionTest>) {
      out[name] = collision_test_name(v);
    } else if constexpr (std::is_same_v<T, CoarseBackend>) {
      out[name] = coarse_backend_name(v);
    } else if constexpr (std::is_same_v<T, std::optional<Plane>>) {
      if (!v) out[name] = nullptr;
      else out[name] = {{"normal", {v->normal.x(), v->normal.y(), v->normal.z()}}, {"d", v->d}};
    } else if constexpr (std::is_same_v<T, float>) {
      // The shortest decimal that reads back as the same float ("0.005", not 0.004999999888241291).
      char buf[32];
      const auto r = std::to_chars(buf, buf + sizeof buf, v);
      out[name] = std::isfinite(v) ? json(std::strtod(std::string(buf, r.ptr).c_str(), nullptr)) : leaf_json(v);
    } else if constexpr (std::is_floating_point_v<T>) {
      out[name] = leaf_json(static_cast<double>(v));
    } else if constexpr (std::is_arithmetic_v<T>) {
      out[name] = v;
    } else {
      Writer child;
      visit(child, v);
      out[name] = std::move(child.out);
    }
  }
};

/// Reads the fields `in` has (each once, type-checked), remembering the first problem; unknown names are
/// problems too.
struct Reader {
  const json& in;
  std::string path;  ///< "recognize.cluster." for the fields of that struct
  std::string* problem;
  std::set<std::string> seen;

  bool failed() const { return !problem->empty(); }
  void fail(const std::string& name, const std::string& why) {
    if (problem->empty()) *problem = path + name + ": " + why;
  }

  template <class T>
  void operator()(const char* name, T& v) {
    seen.insert(name);
    if (failed() || !in.contains(name)) return;
    const json& j = in.at(name);
    if constexpr (std::is_same_v<T, bool>) {
      if (!j.is_boolean()) return fail(name, "expected true or false, got " + j.dump());
      v = j.get<bool>();
    } else if constexpr (std::is_same_v<T, SearchMethod>) {
      if (!j.is_string()) return fail(name, "expected a search name, got " + j.dump());
      auto m = parse_search(j.get<std::string>());
      if (!m) return fail(name, m.message());
      v = *m;
    } else if constexpr (std::is_same_v<T, CollisionTest>) {
      if (j == "solid") v = CollisionTest::Solid;
      else if (j == "shrunk_box") v = CollisionTest::ShrunkBox;
      else return fail(name, "expected \"solid\" or \"shrunk_box\", got " + j.dump());
    } else if constexpr (std::is_same_v<T, CoarseBackend>) {
      auto b = j.is_string() ? parse_coarse_backend(j.get<std::string>()) : std::nullopt;
      if (!b) return fail(name, "expected \"auto\", \"device\" or \"cpu\", got " + j.dump());
      v = *b;
    } else if constexpr (std::is_same_v<T, std::optional<Plane>>) {
      if (j.is_null()) {
        v.reset();
        return;
      }
      if (!j.is_object() || !j.contains("normal") || !j.contains("d") || !j["normal"].is_array() ||
          j["normal"].size() != 3 || !j["d"].is_number())
        return fail(name, "expected null or {\"normal\": [nx, ny, nz], \"d\": metres}, got " + j.dump());
      Plane p;
      for (int k = 0; k < 3; ++k) {
        if (!j["normal"][k].is_number()) return fail(name, "normal: expected 3 numbers");
        p.normal[k] = j["normal"][k].get<double>();
      }
      p.d = j["d"].get<double>();
      if (!p.normal.allFinite() || p.normal.norm() < 1e-9 || !std::isfinite(p.d))
        return fail(name, "the normal must be finite and non-zero and d finite");
      p.d /= p.normal.norm();
      p.normal.normalize();
      v = p;
    } else if constexpr (std::is_floating_point_v<T>) {
      double x = 0;
      if (j.is_number()) x = j.get<double>();
      else if (j.is_string() && (j == "inf" || j == "-inf")) x = j == "inf" ? HUGE_VAL : -HUGE_VAL;
      else return fail(name, "expected a number, got " + j.dump());
      v = static_cast<T>(x);
    } else if constexpr (std::is_integral_v<T>) {
      if (!j.is_number_integer() && !j.is_number_unsigned())
        return fail(name, "expected an integer, got " + j.dump());
      if (j.is_number_unsigned() ? j.get<uint64_t>() > static_cast<uint64_t>(std::numeric_limits<T>::max())
                                 : (j.get<int64_t>() < static_cast<int64_t>(std::numeric_limits<T>::min()) ||
                                    (j.get<int64_t>() > 0 &&
                                     static_cast<uint64_t>(j.get<int64_t>()) >
                                         static_cast<uint64_t>(std::numeric_limits<T>::max()))))
        return fail(name, "out of range: " + j.dump());
      v = j.is_number_unsigned() ? static_cast<T>(j.get<uint64_t>()) : static_cast<T>(j.get<int64_t>());
    } else {
      if (!j.is_object()) return fail(name, "expected an object of fields, got " + j.dump());
      Reader child{j, path + name + ".", problem, {}};
      visit(child, v);
      child.check_unknown();
    }
  }

  void check_unknown() {
    if (failed()) return;
    for (const auto& [k, value] : in.items())
      if (!seen.count(k)) {
        std::string known;
        for (const std::string& s : seen) known += (known.empty() ? "" : ", ") + s;
        return fail(k, "unknown field (this object has: " + known + ")");
      }
  }
};

template <class F>
void visit(F& f, DepthHoleRules& p) {
  f("enabled", p.enabled);
  f("min_jump_m", p.min_jump_m);
  f("jump_per_m2", p.jump_per_m2);
  f("projector_baseline_m", p.projector_baseline_m);
  f("edge_run_px", p.edge_run_px);
}

template <class F>
void visit(F& f, EvidenceParams& p) {
  f("depth_inlier_m", p.depth_inlier_m);
  f("depth_inlier_per_m2", p.depth_inlier_per_m2);
  f("min_saturation", p.min_saturation);
  f("hue_agreement_deg", p.hue_agreement_deg);
  f("ncc_window", p.ncc_window);
  f("site_depth_m", p.site_depth_m);
  f("max_sites", p.max_sites);
  f("holes", p.holes);
}

template <class F>
void visit(F& f, CascadeParams& p) {
  f("enabled", p.enabled);
  f("first_samples", p.first_samples);
  f("z", p.z);
  f("min_samples", p.min_samples);
  f("coarse_backend", p.coarse_backend);
}

template <class F>
void visit(F& f, VerifyParams& p) {
  f("evidence", p.evidence);
  f("min_visible_px", p.min_visible_px);
  f("min_visible_fraction", p.min_visible_fraction);
  f("min_inlier_fraction", p.min_inlier_fraction);
  f("max_conflict_fraction", p.max_conflict_fraction);
  f("min_hue_px", p.min_hue_px);
  f("min_hue_consistency", p.min_hue_consistency);
  f("min_hue_agreement_over_chance", p.min_hue_agreement_over_chance);
  f("min_site_ncc", p.min_site_ncc);
  f("pixel_stride", p.pixel_stride);
  f("cascade", p.cascade);
}

template <class F>
void visit(F& f, ComposeParams& p) {  // exclude_plane and plane[] are set from SceneParams::support
  f("clutter_margin_m", p.clutter_margin_m);
  f("plane_tolerance_m", p.plane_tolerance_m);
  f("max_record_words", p.max_record_words);
  f("initial_record_words", p.initial_record_words);
  f("presize_records", p.presize_records);
}

template <class F>
void visit(F& f, SceneParams& p) {
  f("compose", p.compose);
  f("conflict_weight", p.conflict_weight);
  f("clutter_weight", p.clutter_weight);
  f("duplicity_weight", p.duplicity_weight);
  f("floating_weight", p.floating_weight);
  f("collision_test", p.collision_test);
  f("max_interpenetration_m", p.max_interpenetration_m);
  f("thin_part_fraction", p.thin_part_fraction);
  f("box_shrink", p.box_shrink);
  f("box_margin_m", p.box_margin_m);
  f("support", p.support);
  f("estimate_support", p.estimate_support);
  f("max_penetration_m", p.max_penetration_m);
  f("max_float_m", p.max_float_m);
  f("candidates_must_pass", p.candidates_must_pass);
}

template <class F>
void visit(F& f, SearchParams& p) {
  f("method", p.method);
  f("max_exhaustive", p.max_exhaustive);
  f("max_exhaustive_work", p.max_exhaustive_work);
  f("fallback", p.fallback);
  f("max_evaluations", p.max_evaluations);
  f("ga_population", p.ga_population);
  f("ga_crossover", p.ga_crossover);
  f("ga_mutation", p.ga_mutation);
  f("ga_elite", p.ga_elite);
  f("ga_stall_generations", p.ga_stall_generations);
  f("ga_seed_greedy", p.ga_seed_greedy);
  f("seed", p.seed);
  f("threads", p.threads);
}

template <class F>
void visit(F& f, match::ChangeParams& p) {
  f("abs_threshold_m", p.abs_threshold_m);
  f("rel_threshold_per_m", p.rel_threshold_per_m);
  f("min_changed_neighbours", p.min_changed_neighbours);
  f("window_px", p.window_px);
  f("opening_radius_px", p.opening_radius_px);
  f("min_segment_px", p.min_segment_px);
}

template <class F>
void visit(F& f, match::WorldDepthParams& p) {
  f("abs_threshold_m", p.abs_threshold_m);
  f("rel_threshold_per_m", p.rel_threshold_per_m);
  f("opening_radius_px", p.opening_radius_px);
  f("min_segment_px", p.min_segment_px);
}

template <class F>
void visit(F& f, PlaneParams& p) {
  f("distance_threshold_m", p.distance_threshold_m);
  f("max_iterations", p.max_iterations);
  f("confidence", p.confidence);
  f("min_inliers", p.min_inliers);
  f("seed", p.seed);
}

template <class F>
void visit(F& f, match::AboveParams& p) {
  f("min_height_m", p.min_height_m);
  f("max_height_m", p.max_height_m);
}

template <class F>
void visit(F& f, match::ClusterParams& p) {
  f("tolerance_m", p.tolerance_m);
  f("min_points", p.min_points);
  f("max_points", p.max_points);
}

template <class F>
void visit(F& f, match::RestingParams& p) {
  f("merge_angle_rad", p.merge_angle_rad);
  f("min_margin_fraction", p.min_margin_fraction);
  f("max_orientations", p.max_orientations);
}

template <class F>
void visit(F& f, match::CandidateModelParams& p) {
  f("voxel_m", p.voxel_m);
  f("resting", p.resting);
  f("lookup_cell_m", p.lookup_cell_m);
  f("lookup_margin_m", p.lookup_margin_m);
  f("symmetry_tolerance_voxels", p.symmetry_tolerance_voxels);
}

template <class F>
void visit(F& f, match::CandidateParams& p) {
  f("rotations_about_normal", p.rotations_about_normal);
  f("coarse_iterations", p.coarse_iterations);
  f("refine_best", p.refine_best);
  f("top_k", p.top_k);
  f("coarse_max_correspondence_m", p.coarse_max_correspondence_m);
  f("fine_max_correspondence_m", p.fine_max_correspondence_m);
  f("fine_max_iterations", p.fine_max_iterations);
  f("fine_stall_iterations", p.fine_stall_iterations);
  f("segment_voxel_m", p.segment_voxel_m);
  f("coarse_segment_voxel_m", p.coarse_segment_voxel_m);
  f("fine_rotation_epsilon_rad", p.fine_rotation_epsilon_rad);
  f("fine_translation_epsilon_m", p.fine_translation_epsilon_m);
  f("reject_backfacing", p.reject_backfacing);
  f("duplicate_translation_m", p.duplicate_translation_m);
  f("duplicate_rotation_rad", p.duplicate_rotation_rad);
  f("coverage_occlusion_cells", p.coverage_occlusion_cells);
}

template <class F>
void visit(F& f, match::PpfParams& p) {
  f("model_voxel_fraction", p.model_voxel_fraction);
  f("scene_voxel_fraction", p.scene_voxel_fraction);
  f("angle_step_rad", p.angle_step_rad);
  f("distance_step_fraction", p.distance_step_fraction);
  f("scene_reference_sampling", p.scene_reference_sampling);
  f("position_cluster_fraction", p.position_cluster_fraction);
  f("rotation_cluster_rad", p.rotation_cluster_rad);
  f("normal_neighbours", p.normal_neighbours);
  f("max_candidates", p.max_candidates);
}

template <class F>
void visit(F& f, match::PolishParams& p) {
  f("max_pair_m", p.max_pair_m);
  f("max_iterations", p.max_iterations);
  f("translation_epsilon_m", p.translation_epsilon_m);
  f("rotation_epsilon_rad", p.rotation_epsilon_rad);
  f("score_distance_m", p.score_distance_m);
  f("min_view_cos", p.min_view_cos);
  f("max_move_m", p.max_move_m);
  f("slide_eigen_ratio", p.slide_eigen_ratio);
  f("slide_quantile", p.slide_quantile);
}

template <class F>
void visit(F& f, RecognizeParams& p) {
  f("change", p.change);
  f("world", p.world);
  f("plane", p.plane);
  f("plane_stride_px", p.plane_stride_px);
  f("above", p.above);
  f("cluster", p.cluster);
  f("min_segment_points", p.min_segment_points);
  f("max_extent_slack_m", p.max_extent_slack_m);
  f("min_extent_fraction", p.min_extent_fraction);
  f("candidate_model", p.candidate_model);
  f("polish_voxel_m", p.polish_voxel_m);
  f("polish_segment_voxel_m", p.polish_segment_voxel_m);
  f("polish_extra", p.polish_extra);
  f("threads", p.threads);
  f("explain_rounds", p.explain_rounds);
  f("explain_distance_m", p.explain_distance_m);
  f("twins_above_score", p.twins_above_score);
  f("ppf_below_score", p.ppf_below_score);
  f("clutter_weight", p.clutter_weight);
  f("candidates", p.candidates);
  f("ppf", p.ppf);
  f("polish", p.polish);
}

template <class F>
void visit(F& f, RecognizeSettings& p) {
  f("verify", p.verify);
  f("scene", p.scene);
  f("search", p.search);
  f("recognize", p.recognize);
}

}  // namespace

json settings_json(const RecognizeSettings& settings) {
  RecognizeSettings copy = settings;
  Writer w;
  visit(w, copy);
  return {{"hvs_params_version", 1}, {"verify", w.out["verify"]}, {"scene", w.out["scene"]},
          {"search", w.out["search"]}, {"recognize", w.out["recognize"]}};
}

Status apply_settings_json(const json& doc, RecognizeSettings& settings) {
  if (!doc.is_object()) return Error{"expected a JSON object with verify, scene, search and recognize", ErrorCode::InvalidArgument};
  json body = doc;
  if (body.contains("hvs_params_version")) {
    if (body["hvs_params_version"] != 1)
      return Error{"hvs_params_version: only version 1 is known, got " + body["hvs_params_version"].dump(),
                   ErrorCode::InvalidArgument};
    body.erase("hvs_params_version");
  }
  RecognizeSettings next = settings;
  std::string problem;
  Reader r{body, "", &problem, {}};
  visit(r, next);
  r.check_unknown();
  if (!problem.empty()) return Error{problem, ErrorCode::InvalidArgument};
  if (Status s = next.validate(); !s) return Error{s.message(), ErrorCode::InvalidArgument};
  settings = next;
  return {};
}

Result<RecognizeSettings> load_settings(const std::string& path, const RecognizeSettings& base) {
  Result<std::string> bytes = detail::read_file_bytes(path, uint64_t{1} << 24);
  if (!bytes) return Error{"--params " + bytes.message(), bytes.error().code};
  json doc = json::parse(*bytes, nullptr, false);
  if (doc.is_discarded()) return Error{"--params " + path + ": not valid JSON", ErrorCode::InvalidArgument};
  RecognizeSettings s = base;
  if (Status st = apply_settings_json(doc, s); !st) return Error{"--params " + path + ": " + st.message(), ErrorCode::InvalidArgument};
  return s;
}

}  // namespace hvs::pipeline
