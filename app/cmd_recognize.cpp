// `hvs recognize`: object recognition without input hypotheses. For every image of a BOP dataset: segments (change
// detection against a "before" frame, else a known world rendered at the camera pose, else what stands on the
// dominant support plane), candidates for every (segment, model) by multi-start ICP (point-pair features where
// ICP does not converge), and the scene search of verify_scene over all of them. Writes the members of the best
// scene as a BOP results CSV, a report.json with every stage, and optionally overlay pictures. The pipeline's
// steps are in app/recognizer.hpp; this file reads the dataset, runs them, verifies and writes.
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>

#include "app/commands.hpp"
#include "pipeline/recognize.hpp"
#include "pipeline/dataset_models.hpp"
#include "pipeline/engine.hpp"
#include "pipeline/scene_export.hpp"
#include "core/glb_writer.hpp"
#include "pipeline/pictures.hpp"
#include "app/progress.hpp"
#include "pipeline/report.hpp"
#include "verify/sites.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace hvs::app {
using namespace hvs::pipeline;
namespace {

/// "1,3,4" -> {1, 3, 4}.
Result<std::set<int>> parse_ids(const std::string& s) {
  std::set<int> ids;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    char* end = nullptr;
    const long v = std::strtol(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || v < 0 || v > 999999)
      return Error{"--models: expected obj_ids separated by commas (got '" + s + "')"};
    ids.insert(static_cast<int>(v));
  }
  if (ids.empty()) return Error{"--models: no obj_id given"};
  return ids;
}

const char* generator_name(match::Generator g) {
  return g == match::Generator::PointPairFeatures ? "ppf" : "icp";
}

json rect_json(const match::PixelRect& r) {
  return {{"u0", r.u0}, {"v0", r.v0}, {"width", r.width}, {"height", r.height}};
}

json num(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json image_report(const RecognizedImage& im) {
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

json params_report(const RecognizeParams& p) {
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

/// The overlay: segments tinted, accepted objects outlined with their score and sites.
Result<std::string> write_recognize_overlay(Renderer& renderer, const std::string& dir, const RecognizedImage& im,
                                            const Frame& frame, const std::vector<Hypothesis>& hyps,
                                            const std::vector<HypothesisResult>& results, double min_site_ncc) {
  std::vector<Hypothesis> accepted;
  std::vector<const HypothesisResult*> shown;
  for (const HypothesisResult& r : results)
    if (r.verdict.accepted) accepted.push_back(hyps[r.index]), shown.push_back(&r);
  std::vector<TileRender> tiles;
  if (!accepted.empty()) {
    auto t = renderer.render_tiles(frame.camera, accepted);
    if (!t) return t.error();
    tiles = std::move(t).value();
  }
  std::vector<OverlayItem> items;
  for (size_t i = 0; i < shown.size(); ++i)
    items.push_back({&tiles[i], shown[i]->hypothesis.model_id, im.candidates[shown[i]->index].score, true, "",
                     shown[i]->evidence.sites});
  std::vector<std::vector<int>> segs;
  for (const match::Segment& s : im.segments) segs.push_back(s.pixels);
  const std::string path = (fs::path(dir) / (image_stem(im.scene_id, im.im_id) + "_overlay.png")).string();
  if (Status s = write_overlay(path, frame, items, min_site_ncc, segs); !s) return s.error();
  return path;
}

void print_image(const RecognizedImage& im, const std::vector<HypothesisResult>& results) {
  int n = 0;
  for (const CandidateRecord& r : im.candidates) n += r.accepted;
  std::printf("scene %d image %d: %s, %zu segment(s), %zu candidate(s), %d object(s) recognized, %.2f s "
              "(segmentation %.2f, candidates %.2f, verification %.2f)\n",
              im.scene_id, im.im_id, im.method.c_str(), im.segments.size(), im.candidates.size(), n, im.time_s,
              im.segment_s, im.candidates_s, im.verify_s);
  std::printf("  %7s %7s %6s %5s  %-9s %7s %7s  %s\n", "segment", "pixels", "obj_id", "score", "generator", "fitness",
              "rmse_mm", "t_mm");
  for (const HypothesisResult& r : results) {
    if (!r.verdict.accepted) continue;
    const CandidateRecord& c = im.candidates[r.index];
    const Eigen::Vector3d t = 1e3 * c.c.T_cam_model.t;
    std::printf("  %7d %7zu %6d %5.2f  %-9s %7.3f %7.2f  %.1f %.1f %.1f\n", c.segment,
                im.segments[c.segment].pixels.size(), c.c.model_id, c.score, generator_name(c.c.generator),
                c.c.fitness, 1e3 * c.c.inlier_rmse, t.x(), t.y(), t.z());
  }
  std::fflush(stdout);
}

}  // namespace

int run_recognize(const RecognizeCommandArgs& args) {
  const auto t_start = Clock::now();
  const RecognizeParams params;
  std::vector<RecognizedImage> images;
  json errors = json::array();
  int failures = 0;
  double models_s = 0;
  std::string device = args.backend == "cpu" ? "cpu" : "";
  VerifyParams vparams;
  SceneParams scene_params;
  SearchParams search_params;
  auto problem = [&](ReportError e) {
    std::fprintf(stderr, "hvs recognize: %s\n", e.message.c_str());
    errors.push_back(error_json(e));
    ++failures;
  };
  auto finish = [&](int done) {
    if (!args.report.empty()) {
      json ims = json::array();
      int n_done = 0;
      size_t segs = 0, cands = 0, objects = 0;
      for (const RecognizedImage& im : images) {
        ims.push_back(image_report(im));
        n_done += im.done;
        segs += im.segments.size(), cands += im.candidates.size();
        for (const CandidateRecord& r : im.candidates) objects += r.accepted;
      }
      const json doc = {{"hvs_report_version", 1},
                        {"command", "recognize"},
                        {"dataset", args.dataset},
                        {"world", args.world.empty() ? json(nullptr) : json(args.world)},
                        {"before", args.before.empty() ? json(nullptr) : json(args.before)},
                        {"results_csv", args.out},
                        {"backend", args.backend},
                        {"device", device},
                        {"recognize_params", params_report(params)},
                        {"params", verify_params_json(vparams)},
                        {"search", search_name(search_params.method)},
                        {"scene_params", scene_params_json(scene_params, search_params)},
                        {"summary",
                         {{"images", images.size()},
                          {"images_recognized", n_done},
                          {"images_failed", static_cast<int>(images.size()) - n_done},
                          {"segments", segs},
                          {"candidates", cands},
                          {"objects", objects},
                          {"errors", errors.size()},
                          {"models_s", num(models_s)},
                          {"wall_s", num(seconds_since(t_start))}}},
                        {"images", ims},
                        {"errors", errors}};
      if (Status s = write_json(args.report, doc); !s) {
        std::fprintf(stderr, "hvs recognize: %s\n", s.message().c_str());
        ++failures;
      }
    }
    return failures == 0 && done > 0 ? 0 : (done > 0 ? 1 : 2);
  };

  auto dataset = open_bop_dataset(args.dataset);
  if (!dataset) return problem({args.dataset, 0, -1, -1, dataset.message()}), finish(0);
  for (const std::string& dir : {fs::path(args.out).parent_path().string(), args.overlays, args.export_glb,
                                 args.report.empty() ? std::string() : fs::path(args.report).parent_path().string()}) {
    std::error_code ec;
    if (!dir.empty()) fs::create_directories(dir, ec);
    if (ec) return problem({dir, 0, -1, -1, "cannot create " + dir + ": " + ec.message()}), finish(0);
  }

  // The images: every scene folder with a scene_camera.json, every im_id in it.
  std::map<std::pair<int, int>, BopCameraEntry> cameras;
  {
    std::vector<int> scenes = dataset->scene_ids();
    if (args.scene >= 0) {
      if (std::find(scenes.begin(), scenes.end(), args.scene) == scenes.end())
        return problem({dataset->scene_dir(args.scene), 0, args.scene, -1,
                        dataset->scene_dir(args.scene) + ": no such scene folder"}),
               finish(0);
      scenes = {args.scene};
    }
    for (int scene : scenes) {
      const std::string path = dataset->scene_dir(scene) + "/scene_camera.json";
      if (!fs::exists(path)) {
        if (args.scene >= 0) problem({path, 0, scene, -1, path + ": missing"});
        continue;
      }
      auto cams = read_scene_camera(path);
      if (!cams) {
        problem({path, 0, scene, -1, cams.message()});
        continue;
      }
      for (auto& [im, cam] : *cams)
        if (args.im_id < 0 || im == args.im_id) cameras.emplace(std::pair{scene, im}, cam);
    }
  }
  if (cameras.empty()) {
    std::string what = args.dataset + ": no images";
    if (args.scene >= 0) what += " in scene " + std::to_string(args.scene);
    if (args.im_id >= 0) what += " with im_id " + std::to_string(args.im_id);
    problem({args.dataset, 0, args.scene, args.im_id, what});
    (void)write_bop_results(args.out, {});
    return finish(0);
  }
  if (!args.before.empty() && cameras.size() != 1) {
    problem({args.before, 0, -1, -1,
             "--before " + args.before + " is the before frame of one image, but " + std::to_string(cameras.size()) +
                 " images are selected: choose one with --scene and --im-id"});
    (void)write_bop_results(args.out, {});
    return finish(0);
  }

  // Models: all of models/, or the --models ids (unknown ones reported, the others used).
  const auto t_models = Clock::now();
  std::set<int> ids = dataset_model_ids(*dataset);
  if (!args.models.empty()) {
    auto wanted = parse_ids(args.models);
    if (!wanted) return problem({"", 0, -1, -1, wanted.message()}), finish(0);
    std::set<int> keep;
    for (int id : *wanted) {
      if (ids.count(id)) keep.insert(id);
      else {
        char stem[32];
        std::snprintf(stem, sizeof stem, "obj_%06d", id);
        const std::string f = (fs::path(dataset->root) / "models" / stem).string() + ".{ply,glb,gltf}";
        problem({f, 0, -1, -1, "--models: unknown obj_id " + std::to_string(id) + ": no model file " + f});
      }
    }
    ids = keep;
  }
  LoadedModels loaded = load_dataset_models(*dataset, ids);
  for (const auto& [id, why] : loaded.failed) problem({dataset->model_path(id), 0, -1, -1, why});
  std::vector<Model> models;  // as the verifier sees them (automatic correlation sites)
  for (auto& [id, m] : loaded.models) models.push_back(m);
  if (auto n = prepare_models_for_verification(models); !n) return problem({"", 0, -1, -1, n.message()}), finish(0);
  RenderModelLibrary library;
  std::map<int, MatchModel> match_models;
  std::map<int, std::vector<std::string>> site_names;
  for (const Model& m : models) {
    if (Status s = library.add(m); !s) {
      problem({dataset->model_path(m.id), 0, -1, -1, s.message()});
      continue;
    }
    match::CandidateModelParams dense_params = params.candidate_model;
    dense_params.voxel_m = params.polish_voxel_m;
    dense_params.lookup_cell_m = 0.002;
    dense_params.lookup_margin_m = std::max(params.polish.max_pair_m, params.candidates.fine_max_correspondence_m);
    auto cm = match::CandidateModel::create(loaded.models.at(m.id), params.candidate_model);
    auto dense = cm ? match::CandidateModel::create(loaded.models.at(m.id), dense_params) : cm;
    if (!cm || !dense) {
      problem({dataset->model_path(m.id), 0, -1, -1,
               "obj_id " + std::to_string(m.id) + ": " + (cm ? dense.message() : cm.message())});
      continue;
    }
    match_models.emplace(m.id, MatchModel{&loaded.models.at(m.id), std::move(cm).value(), std::move(dense).value(),
                                          std::nullopt, "", false});
    for (const CorrelationSite& s : m.sites) site_names[m.id].push_back(s.name);
  }
  build_ppf_tables(match_models, params);  // a model without one is reported by the pairs that would use it
  if (match_models.empty()) {
    problem({dataset->root + "/models", 0, -1, -1, dataset->root + "/models: no usable model"});
    (void)write_bop_results(args.out, {});
    return finish(0);
  }

  // The known world, rendered at each camera pose: glTF in the world frame of scene_camera.json's
  // cam_R_w2c / cam_t_w2c when an image has them, else in the camera frame.
  WorldInput world{args.world, false};
  if (!args.world.empty()) {
    ModelLoadOptions o;
    o.id = kWorldModelId;
    auto w = load_model(args.world, o);
    Status added = w ? library.add(*w) : Status(w.error());
    if (!added) problem({args.world, 0, -1, -1, args.world + ": the world cannot be used (" + added.message() +
                                                    "); segmenting by the support plane instead"});
    else world.loaded = true;
  }
  models_s = seconds_since(t_models);

  search_params.method = SearchMethod::Exhaustive;
  auto engine = make_engine(args.backend, args.device, library, vparams);
  if (!engine) return problem({"", 0, -1, -1, engine.message()}), finish(0);
  device = engine->device;
  if (engine->context) std::fprintf(stderr, "hvs recognize: Vulkan device %s\n", engine->device.c_str());

  std::vector<BopResultRow> rows;
  int done = 0;
  Progress progress("recognize", static_cast<long>(cameras.size()), args.progress);
  for (const auto& [key, cam] : cameras) {
    const auto t_image = Clock::now();
    images.emplace_back();
    RecognizedImage& im = images.back();
    im.scene_id = key.first, im.im_id = key.second;
    auto fail = [&](const std::string& file, const std::string& why) {
      im.error = why;
      problem({file, 0, im.scene_id, im.im_id,
               "scene " + std::to_string(im.scene_id) + " image " + std::to_string(im.im_id) + ": " + why});
      progress.tick();
    };
    auto frame = load_bop_frame(*dataset, im.scene_id, im.im_id);
    im.load_s = seconds_since(t_image);
    if (!frame) {
      fail(dataset->scene_dir(im.scene_id), frame.message());
      continue;
    }

    // 1. Segments.
    const auto t_seg = Clock::now();
    char name[32];
    std::snprintf(name, sizeof name, "%06d.png", im.im_id);
    std::string before = args.before;
    if (before.empty()) {
      const fs::path p = fs::path(dataset->scene_dir(im.scene_id)) / "depth_before" / name;
      if (fs::exists(p)) before = p.string();
    } else if (!fs::exists(before)) {
      im.method = "change_detection", im.source = before;
      fail(before, before + ": the before frame does not exist");
      continue;
    }
    if (Status s = segment_image(im, *frame, cam.T_cam_world, before, cam.depth_scale, world, *engine->renderer, params);
        !s) {
      im.segments.clear();
      fail(before.empty() ? (world.loaded ? args.world : dataset->scene_dir(im.scene_id)) : before, s.message());
      continue;
    }
    for (const match::Segment& s : im.segments) im.centroids.push_back(centroid_of(s.points));
    im.segment_s = seconds_since(t_seg);

    // 2. Candidates.
    const auto t_cand = Clock::now();
    generate_candidates(im, match_models, params);
    im.candidates_s = seconds_since(t_cand);

    // 3. The scene search over all of them; then what the accepted objects leave of their segments (touching
    // objects that clustered into one segment) becomes new segments with their own candidates, and the search
    // runs again over everything, up to explain_rounds times.
    const auto t_verify = Clock::now();
    std::vector<Hypothesis> hyps;
    std::vector<HypothesisResult> results;
    ImageRecord& rec = im.verification;
    rec.scene_id = im.scene_id, rec.im_id = im.im_id;
    rec.scene = SceneRecord{};
    bool failed = false;
    double more_candidates_s = 0;  // candidates of the later rounds: counted in candidates_s, not verify_s
    engine->backend->keep_renders(true);  // the rounds verify the earlier candidates again, on the same frame
    for (int round = 0;; ++round) {
      hyps.clear();
      for (const CandidateRecord& r : im.candidates) hyps.push_back({r.c.model_id, r.c.T_cam_model, r.c.fitness});
      SceneParams sp = scene_params;
      if (im.plane) {
        sp.support = SupportPlane{im.plane->normal, im.plane->d};
        sp.clutter_weight = params.clutter_weight;
      }
      im.clutter_weight = sp.clutter_weight;
      if (hyps.empty()) break;
      auto sv = verify_scene(*engine->backend, library, *frame, hyps, vparams, sp, search_params);
      if (!sv) {
        fail(dataset->scene_dir(im.scene_id), "verification: " + sv.message());
        failed = true;
        break;
      }
      SceneRecord scene;
      scene.score = sv->search.score;
      scene.terms = sv->search.terms;
      for (size_t i = 0; i < hyps.size(); ++i)
        if (sv->search.in[i]) scene.members.push_back(static_cast<int>(i));
      scene.groups = sv->problem.groups;
      for (const Collision& c : sv->problem.collisions) scene.collisions.emplace_back(c.a, c.b);
      scene.group_stats = sv->search.groups;
      scene.evaluations = sv->search.evaluations;
      scene.search_s = sv->search.seconds;
      scene.support = sv->problem.support;
      rec.scene = std::move(scene);
      results = std::move(sv->results);
      if (round >= params.explain_rounds) break;
      const size_t first_new = im.segments.size();
      if (Status st = add_unexplained_segments(im, results, match_models, frame->camera.width, params); !st) {
        im.warnings.push_back("explaining away: " + st.message());
        break;
      }
      if (im.segments.size() == first_new) break;
      const auto t_more = Clock::now();
      generate_candidates(im, match_models, params, first_new);
      more_candidates_s += seconds_since(t_more);
      im.candidates_s += seconds_since(t_more);
    }
    engine->backend->keep_renders(false);
    if (failed) continue;
    im.verify_s = rec.verify_s = seconds_since(t_verify) - more_candidates_s;
    im.time_s = rec.time_s = seconds_since(t_image);
    rec.load_s = im.load_s;
    rec.verified = true;
    im.done = true;
    ++done;
    rec.hypotheses.resize(hyps.size());
    for (size_t i = 0; i < hyps.size(); ++i) {
      rec.hypotheses[i].line = static_cast<int>(i);
      rec.hypotheses[i].hypothesis = hyps[i];
      rec.hypotheses[i].site_names = site_names[hyps[i].model_id];
      rec.hypotheses[i].scene_search = true;
    }
    for (const HypothesisResult& r : results) {
      HypothesisRecord& h = rec.hypotheses[r.index];
      h.result = r;
      h.collides_with_lines = r.collides_with;
      if (!r.verdict.accepted) continue;
      CandidateRecord& c = im.candidates[r.index];
      c.accepted = true;
      const double measured = static_cast<double>(r.evidence.measured_px()) * vparams.pixel_stride * vparams.pixel_stride;
      c.score = measured > 0 ? std::clamp(r.marginal / measured, 0.0, 1.0) : 0.0;
      BopResultRow row;
      row.scene_id = im.scene_id, row.im_id = im.im_id, row.time = im.time_s;
      row.hypothesis = r.hypothesis;
      row.hypothesis.prior_score = c.score;
      rows.push_back(row);
    }
    if (!args.export_glb.empty()) {  // the recognised scene as glTF binary (app/scene_export.hpp)
      std::vector<ExportObject> objects;
      for (const HypothesisResult& r : results) {
        auto m = match_models.find(r.hypothesis.model_id);
        if (!r.verdict.accepted || m == match_models.end()) continue;
        const CandidateRecord& c = im.candidates[r.index];
        objects.push_back({m->second.model, r.hypothesis.T_cam_model,
                           "obj_" + std::to_string(r.hypothesis.model_id) + "_candidate_" + std::to_string(r.index),
                           {{"candidate", r.index}, {"obj_id", r.hypothesis.model_id}, {"verdict", "accepted"},
                            {"score", c.score}, {"marginal", r.marginal}, {"segment", c.segment}}});
      }
      nlohmann::json sx = {{"scene_id", im.scene_id}, {"im_id", im.im_id}, {"accepted", objects.size()},
                           {"segments", im.segments.size()}, {"candidates", im.candidates.size()}};
      if (rec.scene) sx["scene_score"] = rec.scene->score;
      const std::string path =
          (fs::path(args.export_glb) / (image_stem(im.scene_id, im.im_id) + "_scene.glb")).string();
      auto bytes = encode_scene_glb(*frame, objects, sx);
      Status w = bytes ? write_file_bytes(path, *bytes) : Status(bytes.error());
      if (w) im.outputs.push_back(path), rec.outputs.push_back(path);
      else problem({path, 0, im.scene_id, im.im_id, "export: " + w.message()});
    }
    if (!args.overlays.empty()) {
      const auto t_overlay = Clock::now();
      auto file = write_recognize_overlay(*engine->renderer, args.overlays, im, *frame, hyps, results,
                                          vparams.min_site_ncc);
      if (file) im.outputs.push_back(*file), rec.outputs.push_back(*file);
      else problem({args.overlays, 0, im.scene_id, im.im_id, "overlay: " + file.message()});
      im.overlay_s = rec.overlay_s = seconds_since(t_overlay);
    }
    progress.tick();
    print_image(im, results);
  }
  progress.finish();
  if (engine->context)
    for (const std::string& m : engine->context->validation_messages())
      problem({"vulkan", 0, -1, -1, "Vulkan validation: " + m});

  if (Status s = write_bop_results(args.out, rows); !s) problem({args.out, 0, -1, -1, s.message()});
  const int code = finish(done);
  std::fprintf(stderr, "hvs recognize: %d of %zu image(s) recognized, %zu object(s), %d problem(s); %s%s%s\n", done,
               images.size(), rows.size(), failures, args.out.c_str(),
               args.report.empty() ? "" : (", " + args.report).c_str(),
               args.overlays.empty() ? "" : (", " + args.overlays + "/").c_str());
  return code;
}

}  // namespace hvs::app
