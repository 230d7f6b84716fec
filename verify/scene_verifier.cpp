// verify_scene: per-hypothesis verdicts, then the scene search (verify/verifier.hpp).
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "render/observed.hpp"
#include "verify/cascade.hpp"
#include "verify/verifier.hpp"

namespace hvs {
namespace {

/// Cells measured for the survivors only, renumbered to request indices (ascending, so every order is kept).
void remap_cells(SceneCells& cells, const std::vector<int>& survivors, size_t n) {
  for (CellEntry& e : cells.entries) e.hyp = survivors[e.hyp];
  std::vector<uint8_t> photometric(n, 0);
  for (size_t k = 0; k < survivors.size() && k < cells.photometric.size(); ++k)
    photometric[survivors[k]] = cells.photometric[k];
  cells.photometric = std::move(photometric);
  cells.hypotheses = static_cast<int>(n);
}

}  // namespace

const HypothesisEvidence* RejectionMemo::reuse(const Hypothesis& h) {
  const auto it = kept_.find(pose_key(h));
  if (it == kept_.end()) return nullptr;
  ++reused_;
  return &it->second;
}

Result<SceneVerification> verify_scene(EvidenceBackend& backend, const RenderModelLibrary& models, const Frame& frame,
                                       const std::vector<Hypothesis>& hyps, const VerifyParams& params,
                                       const SceneParams& scene, const SearchParams& search, RejectionMemo* memo) {
  if (Status s = params.validate(); !s) return s.error();
  if (Status s = scene.validate(); !s) return s.error();
  if (Status s = search.validate(); !s) return s.error();
  ObservedGrids own_grids;  // without a memo, this call's
  ObservedGrids& grids = memo ? memo->grids() : own_grids;
  auto observed = grids.get(frame, params.pixel_stride, params.evidence.holes);
  if (!observed) return observed.error();
  // The support plane first: its points are never clutter (render/scene_cells.hpp).
  SceneParams used = scene;
  std::optional<Plane> support = scene.support;
  if (!support && scene.estimate_support) support = estimate_support_plane(**observed);
  if (support) {
    used.compose.exclude_plane = true;
    for (int k = 0; k < 3; ++k) used.compose.plane[k] = static_cast<float>(support->normal[k]);
    used.compose.plane[3] = static_cast<float>(support->d);
  }
  // The cascade's rejections are never candidates: the cells of the survivors alone are those of every hypothesis
  // with the non-candidates' entries removed, which is all the search reads (keep_entries in verify/scene.cpp).
  CascadeOutcome cascade = run_cascade(backend, frame, hyps, params, &grids);
  if (memo) {  // survivors rejected alone before: their kept evidence stands in for a measurement (stride 0)
    std::vector<int> todo;
    for (int i : cascade.survivors) {
      if (const HypothesisEvidence* kept = memo->reuse(hyps[i])) cascade.evidence[i] = *kept;
      else todo.push_back(i);
    }
    cascade.survivors = std::move(todo);
  }
  // Hypotheses that fail on their own evidence are never candidates either (scene.candidates_must_pass): the
  // cells leave their entries out from the start, as keep_entries would afterwards (render/scene_cells.hpp
  // CellsKeep), so the same cells cost a fraction of the work. The verdict is the one judge_all gives below.
  const VerifyParams judged = detail::judged_params(params);
  CellsKeep keep;
  if (scene.candidates_must_pass)
    keep = [&judged](const std::vector<HypothesisEvidence>& ev) {
      std::vector<uint8_t> flags(ev.size());
      for (size_t k = 0; k < ev.size(); ++k) flags[k] = judge(ev[k], judged).accepted;
      return flags;
    };
  auto measured = detail::score_survivors(hyps, cascade, [&](const std::vector<Hypothesis>& h) {
    return backend.score_scene(**observed, h, used.compose, keep);
  });
  if (!measured) return measured.error();
  const size_t survivors = cascade.survivors.size();
  if (measured->evidence.size() != survivors)
    return Error{"evidence backend returned " + std::to_string(measured->evidence.size()) + " results for " +
                 std::to_string(survivors) + " hypotheses"};
  if (survivors != hyps.size()) remap_cells(measured->cells, cascade.survivors, hyps.size());
  // This call's full-resolution measurements as measured (judge_all rescales their sites), for the memo.
  std::vector<HypothesisEvidence> full = memo ? measured->evidence : std::vector<HypothesisEvidence>{};
  std::vector<HypothesisEvidence> evidence = detail::merge_evidence(std::move(measured->evidence), cascade);
  std::vector<uint32_t> rendered(hyps.size());
  for (size_t i = 0; i < hyps.size(); ++i) rendered[i] = evidence[i].rendered_px;
  SceneVerification out;
  out.results = detail::judge_all(std::move(evidence), hyps, params);
  detail::apply_rejections(out.results, cascade);
  for (size_t k = 0; k < full.size(); ++k) {
    const int i = cascade.survivors[k];
    if (!out.results[i].passed_alone) memo->add(hyps[i], std::move(full[k]));
  }
  std::vector<uint8_t> passed(hyps.size());
  for (size_t i = 0; i < hyps.size(); ++i) passed[i] = out.results[i].passed_alone;

  auto problem = make_scene_problem(std::move(measured->cells), hyps, models, passed, rendered, used, support);
  if (!problem) return problem.error();
  out.problem = std::move(problem).value();
  auto found = search_scene(out.problem, search);
  if (!found) return found.error();
  out.search = std::move(found).value();

  const SceneProblem& pb = out.problem;
  for (size_t g = 0; g < pb.groups.size(); ++g)
    for (int h : pb.groups[g]) out.results[h].group = static_cast<int>(g);
  for (const Collision& c : pb.collisions) {
    out.results[c.a].collides_with.push_back(c.b);
    out.results[c.b].collides_with.push_back(c.a);
  }
  char buf[160];
  for (size_t i = 0; i < hyps.size(); ++i) {
    HypothesisResult& r = out.results[i];
    r.marginal = out.search.marginal[i];
    if (!r.passed_alone) continue;  // keeps its own reason
    if (out.search.in[i]) continue;  // member of X*
    r.verdict.accepted = false;
    if (!pb.candidate[i]) {
      r.verdict.reason = RejectReason::BelowSupport;
      r.verdict.detail = pb.excluded_reason[i];
      continue;
    }
    int blocker = -1;
    for (int o : pb.collides[i])
      if (out.search.in[o]) {
        blocker = o;
        break;
      }
    if (blocker >= 0) {
      r.verdict.reason = RejectReason::Collision;
      std::snprintf(buf, sizeof buf, "%s, a member of the best scene",
                    collision_phrase(pb.collisions, static_cast<int>(i), blocker, "hypothesis " + std::to_string(blocker)).c_str());
    } else {
      r.verdict.reason = RejectReason::NotInBestScene;
      std::snprintf(buf, sizeof buf, "adding it changes the scene score by %.0f px", r.marginal);
    }
    r.verdict.detail = buf;
  }
  // Members first, by descending marginal contribution; then as verify_hypotheses orders.
  std::stable_sort(out.results.begin(), out.results.end(), [](const HypothesisResult& a, const HypothesisResult& b) {
    if (a.verdict.accepted != b.verdict.accepted) return a.verdict.accepted;
    if (a.verdict.accepted) return a.marginal > b.marginal;
    if (a.passed_alone != b.passed_alone) return a.passed_alone;
    return a.verdict.score > b.verdict.score;
  });
  return out;
}

}  // namespace hvs
