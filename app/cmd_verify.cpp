// `hvs verify`: every image of a hypothesis file verified against its observed frame. Writes the accepted
// hypotheses as a BOP results CSV, a report.json with everything, and optionally overlay pictures.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <set>

#include "app/commands.hpp"
#include "pipeline/dataset_models.hpp"
#include "pipeline/engine.hpp"
#include "pipeline/pictures.hpp"
#include "app/progress.hpp"
#include "pipeline/scene_export.hpp"
#include "pipeline/params_json.hpp"
#include "pipeline/report.hpp"
#include "core/glb_writer.hpp"
#include "verify/sites.hpp"

namespace fs = std::filesystem;

namespace hvs::app {
using namespace hvs::pipeline;
namespace {

/// One image's verdicts as a table on stdout, best first.
void print_image(const ImageRecord& im, const std::vector<HypothesisResult>& results,
                 const std::vector<int>& line_of) {
  int accepted = 0;
  for (const HypothesisResult& r : results) accepted += r.verdict.accepted;
  std::printf("scene %d image %d: %zu hypotheses, %d accepted, %.3f s", im.scene_id, im.im_id, results.size(),
              accepted, im.time_s);
  if (im.scene)
    std::printf("; scene score %.0f px, %zu group(s), %zu collision(s), %llu evaluations in %.4f s", im.scene->score,
                im.scene->groups.size(), im.scene->collisions.size(),
                static_cast<unsigned long long>(im.scene->evaluations), im.scene->search_s);
  std::printf("\n  %5s %6s %5s  %-8s %5s %9s  %-20s %s\n", "line", "obj_id", "prior", "verdict", "score", "marginal",
              "reason", "detail");
  for (const HypothesisResult& r : results) {
    char marginal[32] = "-";
    if (im.scene && std::isfinite(r.marginal)) std::snprintf(marginal, sizeof marginal, "%.0f", r.marginal);
    std::printf("  %5d %6d %5.2f  %-8s %5.3f %9s  %-20s %s\n", line_of[r.index], r.hypothesis.model_id,
                r.hypothesis.prior_score, r.verdict.accepted ? "accepted" : "rejected", r.verdict.score, marginal,
                r.verdict.accepted ? "-" : reason_name(r.verdict.reason), r.verdict.detail.c_str());
  }
  std::fflush(stdout);
}

}  // namespace

int run_verify(const VerifyCommandArgs& args) {
  const auto t_start = Clock::now();
  RunReport report;
  report.dataset = args.dataset;
  report.hypotheses_csv = args.hypotheses;
  report.results_csv = args.out;
  report.backend = backend_name(args.backend);
  int failures = 0;
  auto problem = [&](ReportError e) {
    std::fprintf(stderr, "hvs verify: %s\n", e.message.c_str());
    report.errors.push_back(std::move(e));
    ++failures;
  };
  auto finish = [&](int verified_images) {
    report.wall_s = seconds_since(t_start);
    if (!args.report.empty())
      if (Status s = write_report(args.report, report); !s) problem({args.report, 0, -1, -1, s.message()});
    return failures == 0 && verified_images > 0 ? 0 : (verified_images > 0 ? 1 : 2);
  };

  auto dataset = open_bop_dataset(args.dataset);
  if (!dataset) return problem({args.dataset, 0, -1, -1, dataset.message()}), finish(0);
  auto csv = read_bop_results(args.hypotheses);
  if (!csv) return problem({args.hypotheses, 0, -1, -1, csv.message()}), finish(0);
  report.csv_rows = static_cast<int>(csv->rows.size() + csv->errors.size());
  for (const CsvRowError& e : csv->errors) problem({args.hypotheses, e.line, -1, -1, "skipped " + e.message});
  for (const std::string& dir : {fs::path(args.out).parent_path().string(), args.overlays, args.export_glb}) {
    std::error_code ec;
    if (!dir.empty()) fs::create_directories(dir, ec);
    if (ec) return problem({dir, 0, -1, -1, "cannot create " + dir + ": " + ec.message()}), finish(0);
  }

  // The rows of the images asked for, grouped by image in (scene, image) order, CSV order within.
  std::map<std::pair<int, int>, ImageRecord> images;
  std::set<int> obj_ids;
  for (const BopResultRow& r : csv->rows) {
    if ((args.scene >= 0 && r.scene_id != args.scene) || (args.im_id >= 0 && r.im_id != args.im_id)) continue;
    ImageRecord& im = images[{r.scene_id, r.im_id}];
    im.scene_id = r.scene_id, im.im_id = r.im_id;
    im.hypotheses.push_back({r.line, r.hypothesis, std::nullopt, {}, {}});
    obj_ids.insert(r.hypothesis.model_id);
  }
  if (images.empty()) {
    std::string what = args.hypotheses + ": no usable hypotheses";
    if (args.scene >= 0) what += " for scene " + std::to_string(args.scene);
    if (args.im_id >= 0) what += " image " + std::to_string(args.im_id);
    problem({args.hypotheses, 0, args.scene, args.im_id, what});
    (void)write_bop_results(args.out, {});
    return finish(0);
  }

  // Models once; those without correlation sites get automatic ones before they become renderable.
  const auto t_models = Clock::now();
  LoadedModels loaded = load_dataset_models(*dataset, obj_ids);
  for (const std::string& note : model_notes(loaded)) std::fprintf(stderr, "hvs verify: warning: %s\n", note.c_str());
  std::vector<Model> models;
  for (auto& [id, m] : loaded.models) models.push_back(std::move(m));
  if (auto n = prepare_models_for_verification(models); !n) return problem({"", 0, -1, -1, n.message()}), finish(0);
  RenderModelLibrary library;
  std::map<int, const Model*> model_of;  // for the scene export
  for (const Model& m : models) model_of[m.id] = &m;
  std::map<int, std::vector<std::string>> site_names;
  for (const Model& m : models) {
    for (const CorrelationSite& s : m.sites) site_names[m.id].push_back(s.name);
    if (Status s = library.add(m); !s) loaded.failed.emplace(m.id, s.message());
  }
  report.models_s = seconds_since(t_models);
  for (auto& [key, im] : images)
    for (HypothesisRecord& h : im.hypotheses) {
      const int id = h.hypothesis.model_id;
      if (auto f = loaded.failed.find(id); f != loaded.failed.end()) {
        h.error = args.hypotheses + " line " + std::to_string(h.line) + ": unknown obj_id " + std::to_string(id) +
                  ": " + f->second;
        problem({args.hypotheses, h.line, im.scene_id, im.im_id, h.error});
      } else {
        h.site_names = site_names[id];
      }
    }

  // The settings: the defaults or --params, then the flags that were given.
  RecognizeSettings settings;
  if (!args.params.empty()) {
    auto loaded_settings = load_settings(args.params);
    if (!loaded_settings) return problem({args.params, 0, -1, -1, loaded_settings.message()}), finish(0);
    settings = std::move(*loaded_settings);
  }
  if (args.pixel_stride > 0) settings.verify.pixel_stride = args.pixel_stride;
  if (!args.cascade.empty()) settings.verify.cascade.enabled = args.cascade == "on";
  if (!args.search.empty()) {
    auto m = parse_search(args.search);
    if (!m) return problem({"", 0, -1, -1, m.message()}), finish(0);
    settings.search.method = *m;
    if (*m == SearchMethod::Greedy || *m == SearchMethod::Genetic) settings.search.fallback = *m;
  }
  if (args.clutter_weight >= 0) settings.scene.clutter_weight = args.clutter_weight;
  if (!args.support.empty()) {
    settings.scene.support.reset();
    settings.scene.estimate_support = false;
    if (Status st = parse_support(args.support, settings.scene); !st)
      return problem({"", 0, -1, -1, "--support: " + st.message()}), finish(0);
  }
  if (Status st = settings.validate(); !st) return problem({"", 0, -1, -1, st.message()}), finish(0);
  report.settings = settings_json(settings);
  const VerifyParams& params = settings.verify;
  report.params = params;
  const bool scene_search = settings.search.method != SearchMethod::None;
  report.search = search_name(settings.search.method);
  SceneParams scene_params;
  SearchParams search_params;
  if (scene_search) scene_params = settings.scene, search_params = settings.search;
  report.scene_params = scene_params;
  report.search_params = search_params;
  auto engine = make_engine(args.backend, args.device, library, params);
  if (!engine) return problem({"", 0, -1, -1, engine.message()}), finish(0);
  report.device = engine->device;
  if (engine->context) std::fprintf(stderr, "hvs verify: Vulkan device %s\n", engine->device.c_str());

  std::vector<BopResultRow> accepted_rows;
  int verified = 0;
  Progress progress("verify", static_cast<long>(images.size()), args.progress);
  for (auto& [key, im] : images) {
    const auto t_image = Clock::now();
    auto skip = [&](const std::string& why) {
      im.error = why;
      for (HypothesisRecord& h : im.hypotheses)
        if (h.error.empty()) h.error = "image skipped: " + why;
      problem({args.dataset, 0, im.scene_id, im.im_id,
               "scene " + std::to_string(im.scene_id) + " image " + std::to_string(im.im_id) + " skipped: " + why});
      progress.tick();
    };
    std::vector<Hypothesis> hyps;
    std::vector<int> record_of, line_of;  // per hypothesis sent to the verifier
    for (size_t i = 0; i < im.hypotheses.size(); ++i)
      if (im.hypotheses[i].error.empty()) {
        hyps.push_back(im.hypotheses[i].hypothesis);
        record_of.push_back(static_cast<int>(i));
        line_of.push_back(im.hypotheses[i].line);
      }
    if (hyps.empty()) {
      skip("none of its hypotheses has a known model");
      continue;
    }
    auto frame = load_bop_frame(*dataset, im.scene_id, im.im_id);
    im.load_s = seconds_since(t_image);
    if (!frame) {
      skip(frame.message());
      continue;
    }
    const auto t_verify = Clock::now();
    Result<std::vector<HypothesisResult>> results = std::vector<HypothesisResult>{};
    if (scene_search) {
      auto sv = verify_scene(*engine->backend, library, *frame, hyps, params, scene_params, search_params);
      if (sv) {
        SceneRecord rec;
        rec.score = sv->search.score;
        rec.terms = sv->search.terms;
        for (size_t i = 0; i < hyps.size(); ++i)
          if (sv->search.in[i]) rec.members.push_back(line_of[i]);
        for (const auto& g : sv->problem.groups) {
          std::vector<int> lines;
          for (int h : g) lines.push_back(line_of[h]);
          rec.groups.push_back(std::move(lines));
        }
        for (const Collision& c : sv->problem.collisions) {
          rec.collisions.push_back({line_of[c.a], line_of[c.b], c.depth_m});
        }
        rec.group_stats = sv->search.groups;
        rec.evaluations = sv->search.evaluations;
        rec.search_s = sv->search.seconds;
        rec.support = sv->problem.support;
        im.scene = std::move(rec);
        results = std::move(sv->results);
      } else {
        results = sv.error();
      }
    } else {
      results = verify_hypotheses(*engine->backend, *frame, hyps, params);
    }
    im.verify_s = seconds_since(t_verify);
    if (!results) {
      skip(results.message());
      continue;
    }
    im.time_s = seconds_since(t_image);
    im.verified = true;
    ++verified;
    for (const HypothesisResult& r : *results) {
      HypothesisRecord& rec = im.hypotheses[record_of[r.index]];
      rec.result = r;
      rec.scene_search = scene_search;
      for (int o : r.collides_with) rec.collides_with_lines.push_back(line_of[o]);
      if (r.verdict.reason == RejectReason::Collision && rec.result)  // name the blocker by its CSV line
        for (int o : r.collides_with)
          if (im.scene && std::count(im.scene->members.begin(), im.scene->members.end(), line_of[o])) {
            rec.result->verdict.detail = collision_phrase(im.scene->collisions, line_of[r.index], line_of[o],
                                                          "line " + std::to_string(line_of[o])) +
                                         ", a member of the best scene";
            break;
          }
      if (!r.verdict.accepted) continue;
      BopResultRow row;
      row.scene_id = im.scene_id, row.im_id = im.im_id, row.time = im.time_s, row.line = line_of[r.index];
      row.hypothesis = r.hypothesis;
      row.hypothesis.prior_score = bop_result_score(r, scene_search, params.pixel_stride);
      accepted_rows.push_back(row);
    }
    if (!args.export_glb.empty()) {
      ExportNaming naming;
      naming.key = "line";
      naming.id = [&](const HypothesisResult& r) { return line_of[r.index]; };
      const std::vector<ExportObject> objects = accepted_objects(
          *results,
          [&](int id) -> const Model* {
            auto m = model_of.find(id);
            return m == model_of.end() ? nullptr : m->second;
          },
          naming, scene_search);
      nlohmann::json sx = {{"scene_id", im.scene_id}, {"im_id", im.im_id}, {"accepted", objects.size()}};
      if (im.scene) sx["scene_score"] = im.scene->score;
      const std::string path = (fs::path(args.export_glb) / (image_stem(im.scene_id, im.im_id) + "_scene.glb")).string();
      auto bytes = encode_scene_glb(*frame, objects, sx);
      Status w = bytes ? write_file_bytes(path, *bytes) : Status(bytes.error());
      if (w) im.outputs.push_back(path);
      else problem({path, 0, im.scene_id, im.im_id, "export: " + w.message()});
    }
    if (!args.overlays.empty()) {
      const auto t_overlay = Clock::now();
      const std::string base = (fs::path(args.overlays) / image_stem(im.scene_id, im.im_id)).string();
      auto pictures = verification_pictures(*engine->renderer, *frame, hyps, *results, params);
      Status w = pictures ? write_color_png(base + "_overlay.png", pictures->overlay) : Status(pictures.error());
      if (w) w = write_color_png(base + "_depth_error.png", pictures->depth_error);
      if (w) im.outputs = {base + "_overlay.png", base + "_depth_error.png"};
      else problem({args.overlays, 0, im.scene_id, im.im_id, "overlays: " + w.message()});
      im.overlay_s = seconds_since(t_overlay);
    }
    progress.tick();
    for (HypothesisResult& r : *results) r.verdict.detail = im.hypotheses[record_of[r.index]].result->verdict.detail;
    print_image(im, *results, line_of);
  }
  progress.finish();
  if (engine->context)  // with HVS_VK_VALIDATION=1: any message is a bug worth a non-zero exit code
    for (const std::string& m : engine->context->validation_messages())
      problem({"vulkan", 0, -1, -1, "Vulkan validation: " + m});

  for (auto& [key, im] : images) report.images.push_back(std::move(im));
  if (Status s = write_bop_results(args.out, accepted_rows); !s) problem({args.out, 0, -1, -1, s.message()});
  const int code = finish(verified);
  std::fprintf(stderr, "hvs verify: %d of %zu image(s) verified, %zu hypothesis(es) accepted, %d problem(s); %s%s%s\n",
               verified, report.images.size(), accepted_rows.size(), failures, args.out.c_str(),
               args.report.empty() ? "" : (", " + args.report).c_str(),
               args.overlays.empty() ? "" : (", " + args.overlays + "/").c_str());
  return code;
}

}  // namespace hvs::app
