#pragma once
// Internal to verify/: the per-cell terms of the scene objective (verify/scene.hpp), shared by the full
// evaluation and the incremental one of the search.
#include <algorithm>

#include "verify/scene.hpp"

namespace hvs::detail {

/// a and b touch (SceneProblem::touching): no duplicity between them.
inline bool touch(const SceneProblem& pb, int a, int b) {
  if (static_cast<size_t>(a) >= pb.touching.size()) return false;
  const std::vector<int>& t = pb.touching[static_cast<size_t>(a)];
  return std::binary_search(t.begin(), t.end(), b);
}

/// Adds cell c's terms (grid pixels) for subset `in`.
inline void add_cell_terms(const SceneProblem& pb, const Cell& c, const std::vector<uint8_t>& in, SceneTerms& t) {
  const CellEntry* e = pb.cells.entries.data() + c.first;
  const CellEntry* winner = nullptr;
  bool near = false;
  uint32_t dup = 0;
  for (uint32_t k = 0; k < c.count; ++k) {
    if (!in[e[k].hyp]) continue;
    if (e[k].state == PixelState::Near) {
      near = true;
      continue;
    }
    if (!winner) winner = &e[k];
    else dup += e[k].state == PixelState::Inlier && !touch(pb, winner->hyp, e[k].hyp);
  }
  if (!winner) {
    if (near) t.clutter += c.pixels;
    return;
  }
  t.duplicity += static_cast<double>(dup) * c.pixels;
  if (winner->state == PixelState::Inlier) t.explained += pb.cells.inlier_value(c, *winner);
  else if (winner->state == PixelState::Conflict) t.conflict += c.pixels;
}

/// The cell's contribution to the bracket of the objective, in frame pixels.
inline double cell_value(const SceneProblem& pb, const Cell& c, const std::vector<uint8_t>& in) {
  SceneTerms t;
  add_cell_terms(pb, c, in, t);
  const SceneParams& p = pb.params;
  return pb.pixel_area * (t.explained - p.conflict_weight * t.conflict - p.clutter_weight * t.clutter -
                          p.duplicity_weight * t.duplicity);
}

/// F(X) term of member h: its cost when it floats and no member of X may support it.
inline double floating_term(const SceneProblem& pb, int h, const std::vector<uint8_t>& in) {
  if (!pb.floating[h]) return 0;
  for (int s : pb.supporters[h])
    if (in[s]) return 0;
  return pb.floating_cost[h];
}

}  // namespace hvs::detail
