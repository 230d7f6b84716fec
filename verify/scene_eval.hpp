#pragma once
// Internal to verify/: the per-cell terms of the scene objective (verify/scene.hpp), shared by the full
// evaluation and the incremental one of the search.
#include <algorithm>
#include <cstdint>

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

/// A cell's terms for subset `in` as exact integers (grid pixels; explained in 1 / kExplainedUnit of a pixel, the
/// common denominator of the hue and intensity colour terms): sums over cells are then the same in any order, so
/// the search's incremental score of a subset does not depend on the path that reached it.
struct CellCounts {
  int64_t explained = 0, conflict = 0, clutter = 0, duplicity = 0;
  CellCounts& operator+=(const CellCounts& o) {
    explained += o.explained, conflict += o.conflict, clutter += o.clutter, duplicity += o.duplicity;
    return *this;
  }
  CellCounts& operator-=(const CellCounts& o) {
    explained -= o.explained, conflict -= o.conflict, clutter -= o.clutter, duplicity -= o.duplicity;
    return *this;
  }
};
constexpr int64_t kExplainedUnit = 128 * 255;  ///< SceneCells::inlier_value = (255 hue_sum + 128 gray_sum) / this

/// add_cell_terms in CellCounts.
inline CellCounts cell_counts(const SceneProblem& pb, const Cell& c, const std::vector<uint8_t>& in) {
  const CellEntry* e = pb.cells.entries.data() + c.first;
  const CellEntry* winner = nullptr;
  bool near = false;
  int64_t dup = 0;
  for (uint32_t k = 0; k < c.count; ++k) {
    if (!in[e[k].hyp]) continue;
    if (e[k].state == PixelState::Near) {
      near = true;
      continue;
    }
    if (!winner) winner = &e[k];
    else dup += e[k].state == PixelState::Inlier && !touch(pb, winner->hyp, e[k].hyp);
  }
  CellCounts t;
  if (!winner) {
    if (near) t.clutter = c.pixels;
    return t;
  }
  t.duplicity = dup * c.pixels;
  if (winner->state == PixelState::Inlier)
    t.explained = pb.cells.photometric[winner->hyp]
                      ? static_cast<int64_t>(255 * winner->hue_sum + 128 * winner->gray_sum)
                      : kExplainedUnit * c.pixels;
  else if (winner->state == PixelState::Conflict) t.conflict = c.pixels;
  return t;
}

/// The bracket of the objective (without the floating term) from summed CellCounts, in frame pixels.
inline double counts_value(const SceneProblem& pb, const CellCounts& t) {
  const SceneParams& p = pb.params;
  return pb.pixel_area * (static_cast<double>(t.explained) / static_cast<double>(kExplainedUnit) -
                          p.conflict_weight * static_cast<double>(t.conflict) -
                          p.clutter_weight * static_cast<double>(t.clutter) -
                          p.duplicity_weight * static_cast<double>(t.duplicity));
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
