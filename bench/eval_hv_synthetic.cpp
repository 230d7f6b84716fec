// Scores `hvs verify` and `hvs recognize` on the labelled development benchmark ../shared/data/hv_synthetic_dev
// (its README: 16 scenes, 304 labelled hypotheses). bench/hv_synthetic.sh runs the two commands and then this.
//
//   eval_hv_synthetic verify    DATA_DIR REPORT.json        (hvs verify's report over DATA_DIR/hypotheses.csv)
//   eval_hv_synthetic recognize DATA_DIR RESULTS.csv [REPORT.json]
//
// verify: acceptance precision, recall and F1 against labels.csv, and every correct hypothesis that was rejected
// with its reason (a collision says whether the other hypothesis is a correct one too), and every wrong one
// accepted with its kind. recognize: an object counts as found when a reported row of its model is within
// MSSD < 0.1 x diameter of it (BOP's maximum symmetry-aware surface distance over the model's vertices, with
// the symmetries of models_info.json; continuous ones in 1-degree steps), each row matching one object; recall,
// precision, per-model recall, the misses with their nearest row, and the median time per image (REPORT.json).
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "core/bop.hpp"
#include "core/model_files.hpp"

namespace {

using nlohmann::json;
using namespace hvs;

json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    std::fprintf(stderr, "eval_hv_synthetic: cannot read %s\n", path.c_str());
    std::exit(2);
  }
  return json::parse(in);
}

struct Label {
  int obj_id = 0, label = 0, gt_index = -1;
  std::string kind;
};

/// labels.csv, by (scene, im, row).
std::map<std::tuple<int, int, int>, Label> read_labels(const std::string& path) {
  std::map<std::tuple<int, int, int>, Label> out;
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    if (f.size() < 9) continue;
    Label l;
    l.obj_id = std::stoi(f[4]);
    l.label = std::stoi(f[5]);
    l.kind = f[6];
    l.gt_index = std::stoi(f[8]);
    out[{std::stoi(f[0]), std::stoi(f[1]), std::stoi(f[2])}] = l;
  }
  return out;
}

int run_verify(const std::string& data, const std::string& report_path) {
  const auto labels = read_labels(data + "/labels.csv");
  const json report = read_json(report_path);
  int tp = 0, fp = 0, fn = 0, positives = 0;
  std::map<std::string, int> miss_reasons, false_kinds;
  std::vector<std::string> misses, false_accepts;
  for (const json& im : report.at("images")) {
    const int scene = im.at("scene_id"), imid = im.at("im_id");
    std::map<int, const json*> by_line;
    for (const json& h : im.at("hypotheses")) by_line[h.at("line").get<int>()] = &h;
    for (const auto& [line, h] : by_line) {
      const int row = line - 2;  // line 1 is the header
      auto it = labels.find({scene, imid, row});
      if (it == labels.end()) continue;
      const Label& l = it->second;
      const bool accepted = h->value("accepted", false);
      positives += l.label;
      if (accepted && l.label) ++tp;
      if (accepted && !l.label) {
        ++fp;
        ++false_kinds[l.kind];
        char b[160];
        std::snprintf(b, sizeof b, "  scene %2d row %3d obj %d %-15s accepted", scene, row, l.obj_id, l.kind.c_str());
        false_accepts.push_back(b);
      }
      if (!accepted && l.label) {
        ++fn;
        std::string reason = h->value("reason", "?");
        if (reason == "collision") {
          bool with_correct = false;
          for (int o : h->value("collides_with_lines", std::vector<int>{})) {
            auto ol = labels.find({scene, imid, o - 2});
            with_correct = with_correct || (ol != labels.end() && ol->second.label == 1);
          }
          reason += with_correct ? " (with a correct one)" : " (with a wrong one)";
        }
        ++miss_reasons[reason];
        char b[256];
        std::snprintf(b, sizeof b, "  scene %2d row %3d obj %d %-12s %-34s inliers %.3f conflicts %.3f %s", scene, row,
                      l.obj_id, l.kind.c_str(), reason.c_str(), h->value("inlier_fraction", 0.0),
                      h->value("conflict_fraction", 0.0), h->value("detail", std::string()).c_str());
        misses.push_back(b);
      }
    }
  }
  const double precision = tp + fp ? static_cast<double>(tp) / (tp + fp) : 0;
  const double recall = positives ? static_cast<double>(tp) / positives : 0;
  const double f1 = precision + recall > 0 ? 2 * precision * recall / (precision + recall) : 0;
  std::printf("hvs verify on hv_synthetic_dev: %d correct of %d accepted, %d correct in all\n", tp, tp + fp, positives);
  std::printf("  precision %.3f  recall %.3f  F1 %.3f\n", precision, recall, f1);
  std::printf("correct hypotheses rejected (%d):\n", fn);
  for (const auto& [r, n] : miss_reasons) std::printf("  %-40s %d\n", r.c_str(), n);
  for (const std::string& m : misses) std::printf("%s\n", m.c_str());
  std::printf("wrong hypotheses accepted (%d):\n", fp);
  for (const auto& [k, n] : false_kinds) std::printf("  %-40s %d\n", k.c_str(), n);
  for (const std::string& m : false_accepts) std::printf("%s\n", m.c_str());
  return 0;
}

/// The model's symmetry transforms (identity first): the discrete ones of models_info.json (4x4, mm) and the
/// continuous ones in 1-degree steps.
std::vector<Pose> symmetries(const json& info) {
  std::vector<Pose> out{Pose{}};
  if (info.contains("symmetries_discrete"))
    for (const json& m : info["symmetries_discrete"]) {
      Pose p;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) p.R(r, c) = m[r * 4 + c].get<double>();
        p.t[r] = m[r * 4 + 3].get<double>() * 1e-3;
      }
      out.push_back(p);
    }
  if (info.contains("symmetries_continuous"))
    for (const json& s : info["symmetries_continuous"]) {
      const Eigen::Vector3d axis(s["axis"][0].get<double>(), s["axis"][1].get<double>(), s["axis"][2].get<double>());
      const Eigen::Vector3d offset =
          1e-3 * Eigen::Vector3d(s["offset"][0].get<double>(), s["offset"][1].get<double>(), s["offset"][2].get<double>());
      const std::vector<Pose> base = out;
      for (int deg = 1; deg < 360; ++deg) {
        Pose rot;
        rot.R = Eigen::AngleAxisd(deg * M_PI / 180.0, axis.normalized()).toRotationMatrix();
        rot.t = offset - rot.R * offset;
        for (const Pose& b : base) out.push_back(rot * b);
      }
    }
  return out;
}

/// BOP's MSSD [m]: min over the symmetries S of max over the vertices x of |T_est x - T_gt S x|.
double mssd(const std::vector<Eigen::Vector3d>& pts, const std::vector<Pose>& syms, const Pose& est, const Pose& gt) {
  double best = 1e30;
  for (const Pose& s : syms) {
    const Pose g = gt * s;
    double worst = 0;
    for (const Eigen::Vector3d& x : pts) {
      worst = std::max(worst, (est * x - g * x).squaredNorm());
      if (worst >= best) break;
    }
    best = std::min(best, worst);
  }
  return std::sqrt(best);
}

int run_recognize(const std::string& data, const std::string& results, const std::string& report_path) {
  const std::string root = data + "/dataset";
  auto ds = open_bop_dataset(root);
  if (!ds) return std::fprintf(stderr, "eval_hv_synthetic: %s\n", ds.message().c_str()), 2;
  const json info = read_json(root + "/models/models_info.json");
  auto rows = read_bop_results(results);
  if (!rows) return std::fprintf(stderr, "eval_hv_synthetic: %s\n", rows.message().c_str()), 2;
  std::map<int, std::vector<Eigen::Vector3d>> points;
  std::map<int, std::vector<Pose>> syms;
  std::map<int, double> diameter;
  auto model = [&](int id) {
    if (points.count(id)) return;
    auto m = load_bop_model(*ds, id);
    std::vector<Eigen::Vector3d> p;
    if (m)
      for (size_t i = 0; i < m->positions.size(); i += std::max<size_t>(1, m->positions.size() / 3000))
        p.push_back(m->positions[i].cast<double>());  // at most ~3,000 vertices: MSSD to well under a millimetre
    points[id] = p;
    syms[id] = symmetries(info.at(std::to_string(id)));
    diameter[id] = info.at(std::to_string(id)).at("diameter").get<double>() * 1e-3;
  };
  int found = 0, objects = 0, reported = 0, right = 0;
  std::map<int, std::pair<int, int>> per_model;  // obj -> (found, instances)
  std::vector<std::string> misses, inventions;
  for (int scene : ds->scene_ids()) {
    auto gt = read_scene_gt(ds->scene_dir(scene) + "/scene_gt.json");
    if (!gt) continue;
    for (const auto& [im, instances] : *gt) {
      std::vector<const BopResultRow*> mine;
      for (const BopResultRow& r : rows->rows)
        if (r.scene_id == scene && r.im_id == im) mine.push_back(&r);
      reported += static_cast<int>(mine.size());
      std::vector<bool> used(mine.size(), false);
      for (const BopGtEntry& g : instances) {
        model(g.obj_id);
        ++objects;
        ++per_model[g.obj_id].second;
        double best = 1e30;
        int best_k = -1;
        for (size_t k = 0; k < mine.size(); ++k) {
          if (mine[k]->hypothesis.model_id != g.obj_id) continue;
          const double e = mssd(points[g.obj_id], syms[g.obj_id], mine[k]->hypothesis.T_cam_model, g.T_cam_model);
          if (!used[k] && e < best) best = e, best_k = static_cast<int>(k);
        }
        if (best_k >= 0 && best < 0.1 * diameter[g.obj_id]) {
          used[best_k] = true;
          ++found;
          ++per_model[g.obj_id].first;
        } else {
          char b[200];
          if (best_k >= 0)
            std::snprintf(b, sizeof b, "  scene %2d obj %d missed: the nearest row of its model is %.1f mm (MSSD) off",
                          scene, g.obj_id, best * 1e3);
          else
            std::snprintf(b, sizeof b, "  scene %2d obj %d missed: no row of its model", scene, g.obj_id);
          misses.push_back(b);
        }
      }
      for (size_t k = 0; k < mine.size(); ++k) {
        right += used[k];
        if (!used[k]) {
          char b[160];
          std::snprintf(b, sizeof b, "  scene %2d obj %d reported where none is (score %.2f)", scene,
                        mine[k]->hypothesis.model_id, mine[k]->hypothesis.prior_score);
          inventions.push_back(b);
        }
      }
    }
  }
  const double recall = objects ? static_cast<double>(found) / objects : 0;
  const double precision = reported ? static_cast<double>(right) / reported : 0;
  std::printf("hvs recognize on hv_synthetic_dev: %d of %d objects found, %d of %d reported rows right\n", found,
              objects, right, reported);
  std::printf("  recall %.3f  precision %.3f\n", recall, precision);
  std::printf("per model (found / instances):");
  for (const auto& [id, fr] : per_model) std::printf("  obj %d %d/%d", id, fr.first, fr.second);
  std::printf("\n");
  for (const std::string& m : misses) std::printf("%s\n", m.c_str());
  for (const std::string& m : inventions) std::printf("%s\n", m.c_str());
  if (!report_path.empty()) {
    const json report = read_json(report_path);
    std::vector<double> t;
    for (const json& im : report.at("images"))
      if (im.contains("time_s") && im["time_s"].is_number()) t.push_back(im["time_s"].get<double>());
    std::sort(t.begin(), t.end());
    if (!t.empty())
      std::printf("time per image: median %.2f s, max %.2f s (%zu images)\n", t[t.size() / 2], t.back(), t.size());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode == "verify" && argc == 4) return run_verify(argv[2], argv[3]);
  if (mode == "recognize" && (argc == 4 || argc == 5)) return run_recognize(argv[2], argv[3], argc == 5 ? argv[4] : "");
  std::fprintf(stderr,
               "usage: eval_hv_synthetic verify DATA_DIR REPORT.json\n"
               "       eval_hv_synthetic recognize DATA_DIR RESULTS.csv [REPORT.json]\n");
  return 2;
}
