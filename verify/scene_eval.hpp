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

/// Who explains cell c under subset `in`: the nearest covering member (none: nullptr), whether a member is near
/// it, and how many members other than the winner are depth inliers there without touching it.
struct CellWinner {
  const CellEntry* winner = nullptr;
  bool near = false;
  uint32_t dup = 0;
};
inline CellWinner cell_winner(const SceneProblem& pb, const Cell& c, const std::vector<uint8_t>& in) {
  const CellEntry* e = pb.cells.entries.data() + c.first;
  CellWinner w;
  for (uint32_t k = 0; k < c.count; ++k) {
    if (!in[e[k].hyp]) continue;
    if (e[k].state == PixelState::Near) {
      w.near = true;
      continue;
    }
    if (!w.winner) w.winner = &e[k];
    else w.dup += e[k].state == PixelState::Inlier && !touch(pb, w.winner->hyp, e[k].hyp);
  }
  return w;
}

/// Adds cell c's terms (grid pixels) for subset `in`.
inline void add_cell_terms(const SceneProblem& pb, const Cell& c, const std::vector<uint8_t>& in, SceneTerms& t) {
  const CellWinner w = cell_winner(pb, c, in);
  if (!w.winner) {
    if (w.near) t.clutter += c.pixels;
    return;
  }
  t.duplicity += static_cast<double>(w.dup) * c.pixels;
  if (w.winner->state == PixelState::Inlier) t.explained += pb.cells.inlier_value(c, *w.winner);
  else if (w.winner->state == PixelState::Conflict) t.conflict += c.pixels;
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
  const CellWinner w = cell_winner(pb, c, in);
  CellCounts t;
  if (!w.winner) {
    if (w.near) t.clutter = c.pixels;
    return t;
  }
  t.duplicity = static_cast<int64_t>(w.dup) * c.pixels;
  if (w.winner->state == PixelState::Inlier)
    t.explained = pb.cells.photometric[w.winner->hyp]
                      ? static_cast<int64_t>(255 * w.winner->hue_sum + 128 * w.winner->gray_sum)
                      : kExplainedUnit * c.pixels;
  else if (w.winner->state == PixelState::Conflict) t.conflict = c.pixels;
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

/// F(X) term of member h: its cost when it floats and no member of X may support it.
inline double floating_term(const SceneProblem& pb, int h, const std::vector<uint8_t>& in) {
  if (!pb.floating[h]) return 0;
  for (int s : pb.supporters[h])
    if (in[s]) return 0;
  return pb.floating_cost[h];
}

}  // namespace hvs::detail
