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
#include "core/model_files.hpp"
#include "pipeline/pictures.hpp"
#include "app/progress.hpp"
#include "pipeline/params_json.hpp"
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

json num(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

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
  RecognizeSettings settings;
  const Backend backend = args.backend;
  std::vector<RecognizedImage> images;
  json errors = json::array();
  int failures = 0;
  double models_s = 0;
  std::string device = backend == Backend::Cpu ? "cpu" : "";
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
        ims.push_back(recognized_image_json(im));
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
                        {"backend", backend_name(backend)},
                        {"device", device},
                        {"recognize_params", recognize_params_json(settings.recognize)},
                        {"params", verify_params_json(settings.verify)},
                        {"search", search_name(settings.search.method)},
                        {"scene_params", scene_params_json(settings.scene, settings.search)},
                        {"settings", settings_json(settings)},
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

  if (!args.params.empty()) {  // the settings: the defaults or --params
    auto loaded_settings = load_settings(args.params);
    if (!loaded_settings) return problem({args.params, 0, -1, -1, loaded_settings.message()}), finish(0);
    settings = std::move(*loaded_settings);
  }
  if (!args.cascade.empty()) settings.verify.cascade.enabled = args.cascade == "on";
  auto dataset = open_bop_dataset(args.dataset);
  if (!dataset) return problem({args.dataset, 0, -1, -1, dataset.message()}), finish(0);
  for (const std::string& dir : {fs::path(args.out).parent_path().string(), args.overlays, args.export_glb,
                                 args.report.empty() ? std::string() : fs::path(args.report).parent_path().string()}) {
    std::error_code ec;
    if (!dir.empty()) fs::create_directories(dir, ec);
    if (ec) return problem({dir, 0, -1, -1, "cannot create " + dir + ": " + ec.message()}), finish(0);
  }

  // The images: every scene folder with a scene_camera.json, every im_id in it.
  auto selected = dataset_images(*dataset, args.scene, args.im_id);
  if (!selected) {
    problem({args.dataset, 0, args.scene, args.im_id, selected.message()});
    (void)write_bop_results(args.out, {});
    return finish(0);
  }
  for (const auto& [file, message] : selected->problems) problem({file, 0, -1, -1, message});
  const std::map<std::pair<int, int>, BopCameraEntry>& cameras = selected->cameras;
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
        const std::string f = (fs::path(dataset->root) / "models" / model_file_stem(id)).string() + ".{ply,glb,gltf}";
        problem({f, 0, -1, -1, "--models: unknown obj_id " + std::to_string(id) + ": no model file " + f});
      }
    }
    ids = keep;
  }
  LoadedModels loaded = load_dataset_models(*dataset, ids);
  for (const auto& [id, why] : loaded.failed) problem({dataset->model_path(id), 0, -1, -1, why});
  for (const std::string& note : model_notes(loaded)) std::fprintf(stderr, "hvs recognize: warning: %s\n", note.c_str());
  auto prepared = prepare_recognition_models(std::move(loaded.models), settings.recognize);
  if (!prepared) return problem({"", 0, -1, -1, prepared.message()}), finish(0);
  RecognitionModels& rm = **prepared;
  for (const auto& [id, why] : rm.problems) problem({dataset->model_path(id), 0, -1, -1, why});
  RenderModelLibrary& library = rm.library;
  std::map<int, MatchModel>& match_models = rm.match;
  if (match_models.empty()) {
    problem({dataset->root + "/models", 0, -1, -1, dataset->root + "/models: no usable model"});
    (void)write_bop_results(args.out, {});
    return finish(0);
  }

  // The known world, rendered at each camera pose: glTF in the world frame of scene_camera.json's
  // cam_R_w2c / cam_t_w2c when an image has them, else in the camera frame.
  int world_id = -1;
  if (!args.world.empty()) {
    ModelLoadOptions o;
    o.id = kWorldModelId;
    auto w = load_model(args.world, o);
    Status added = w ? library.add(*w) : Status(w.error());
    if (!added) problem({args.world, 0, -1, -1, args.world + ": the world cannot be used (" + added.message() +
                                                    "); segmenting by the support plane instead"});
    else world_id = kWorldModelId;
  }
  models_s = seconds_since(t_models);

  auto engine = make_engine(backend, args.device, library, settings.verify);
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
    if (!frame) {
      im.load_s = seconds_since(t_image);
      fail(dataset->scene_dir(im.scene_id), frame.message());
      continue;
    }
    // The before frame: --before, else the scene's depth_before/IM.png when there is one.
    const std::string before_path = before_frame_path(*dataset, im.scene_id, im.im_id, args.before);
    if (!args.before.empty() && !fs::exists(before_path)) {
      im.method = "change_detection", im.source = before_path;
      im.load_s = seconds_since(t_image);
      fail(before_path, before_path + ": the before frame does not exist");
      continue;
    }
    std::optional<DepthImage> before;
    if (!before_path.empty()) {
      auto b = read_depth_png(before_path, cam.depth_scale);
      if (!b) {
        im.method = "change_detection", im.source = before_path;
        im.load_s = seconds_since(t_image);
        fail(before_path, before_path + ": " + b.message());
        continue;
      }
      before = std::move(*b);
    }
    im.load_s = seconds_since(t_image);

    RecognizeInput in;
    in.frame = &*frame;
    in.T_cam_world = cam.T_cam_world;
    in.before = before ? &*before : nullptr;
    in.before_name = before_path;
    in.world_model_id = world_id;
    in.world_name = args.world;
    if (Status s = recognize_image(im, in, *engine, library, match_models, settings); !s) {
      fail(im.method == "change_detection" ? before_path
                                           : (world_id >= 0 ? args.world : dataset->scene_dir(im.scene_id)),
           s.message());
      continue;
    }
    ++done;
    rows.insert(rows.end(), im.rows.begin(), im.rows.end());
    ImageRecord& rec = im.verification;
    if (!args.export_glb.empty()) {  // the recognised scene as glTF binary (pipeline/scene_export.hpp)
      nlohmann::json sx = {{"scene_id", im.scene_id}, {"im_id", im.im_id}, {"segments", im.segments.size()},
                           {"candidates", im.candidates.size()}};
      const std::string path =
          (fs::path(args.export_glb) / (image_stem(im.scene_id, im.im_id) + "_scene.glb")).string();
      ExportNaming naming;
      naming.key = "candidate";
      naming.more = [&](const HypothesisResult& r, nlohmann::json& ex) {
        ex["score"] = im.candidates[r.index].score;
        ex["segment"] = im.candidates[r.index].segment;
      };
      const std::vector<ExportObject> objects = accepted_objects(
          im.results,
          [&](int id) -> const Model* {
            auto m = rm.models.find(id);
            return m == rm.models.end() ? nullptr : &m->second;
          },
          naming, true);
      sx["accepted"] = objects.size();
      if (rec.scene) sx["scene_score"] = rec.scene->score;
      auto bytes = encode_scene_glb(*frame, objects, sx);
      Status w = bytes ? write_file_bytes(path, *bytes) : Status(bytes.error());
      if (w) im.outputs.push_back(path), rec.outputs.push_back(path);
      else problem({path, 0, im.scene_id, im.im_id, "export: " + w.message()});
    }
    if (!args.overlays.empty()) {
      const auto t_overlay = Clock::now();
      const std::string path = (fs::path(args.overlays) / (image_stem(im.scene_id, im.im_id) + "_overlay.png")).string();
      std::vector<double> scores;
      for (const CandidateRecord& c : im.candidates) scores.push_back(c.score);
      std::vector<std::vector<int>> segments;
      for (const match::Segment& g : im.segments) segments.push_back(g.pixels);
      auto png = recognition_overlay(*engine->renderer, *frame, im.hypotheses, im.results, scores, segments,
                                     settings.verify.min_site_ncc);
      Status w = png ? write_color_png(path, *png) : Status(png.error());
      if (w) im.outputs.push_back(path), rec.outputs.push_back(path);
      else problem({path, 0, im.scene_id, im.im_id, "overlay: " + w.message()});
      im.overlay_s = rec.overlay_s = seconds_since(t_overlay);
    }
    progress.tick();
    print_image(im, im.results);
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
