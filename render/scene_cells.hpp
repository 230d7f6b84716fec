#pragma once
// Composition of hypothesis tiles for scene scoring: which hypotheses could show at each pixel, in depth order,
// and how each would explain it. The scene score of any subset X (verify/scene.hpp) is then a sum over "cells"
// -- sets of pixels that share the same depth-ordered list of (hypothesis, state) entries -- so a subset is
// scored in O(cells) without touching pixels again, and without re-rendering anything.
//
// For a pixel i (on the grid of ObservedFrame::stride) and a hypothesis h whose tile ROI contains i:
//   covered by h (tile alpha != 0)  -> state = h's per-pixel class of render/evidence.hpp:
//                                      NoDepth, Inlier (with its colour value f_C), Occluded, Conflict;
//                                      ordered by h's rendered depth D_h(i) (ties by hypothesis index)
//   not covered, but near h          -> state Near (no depth order; after the covered entries, by index).
//     near: D_obs(i) > 0, the observed point P(i) lies in h's oriented box grown by clutter_margin_m and, with
//     ComposeParams::exclude_plane, not on the given plane (the support),
//     in float exactly as near_box_contains() writes it (the GPU uses the same operations, no fused
//     multiply-add), with P(i) = (((u - cx) * inv_fx) * z, ((v - cy) * inv_fy) * z, z), inv_f = float(1 / f).
//   otherwise no entry.
// A cell holds the number of its pixels and, per entry, the sums of the colour values over them (integers: hue
// terms 128 - d_hue8, intensity terms 255 - |dI8|, as in evidence.hpp), so all sums are exact and the GPU path
// (render/gpu_scorer, shaders/compose.comp) and this CPU reference give identical cells.
//
// GPU path: pixels with a single entry are not listed; their cells are the hypothesis's evidence counters minus
// its entries in multi-entry pixels (plus one counter of single Near pixels). Multi-entry pixels come back as
// compact records and are reduced into cells here (build_cells_from_records).
#include <cstdint>
#include <functional>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/hypothesis.hpp"
#include "render/evidence.hpp"
#include "render/observed.hpp"
#include "render/renderer.hpp"

namespace hvs {

struct ComposeParams {
  /// An observed point within this distance of a hypothesis's oriented box is "near" it: unexplained near
  /// points are the clutter term of the scene score [m].
  float clutter_margin_m = 0.01f;
  /// Observed points within plane_tolerance_m of this plane (plane[0..2] . P + plane[3] = 0, camera frame, in
  /// float as on_plane() writes it) are never near: the table around an object is not clutter.
  bool exclude_plane = false;
  float plane[4] = {0, 0, 0, 0};
  float plane_tolerance_m = 0.01f;
  /// Largest number of multi-entry words the GPU may return per frame (buffer bound, grows on demand up to this).
  uint32_t max_record_words = 64u << 20;
  uint32_t initial_record_words = 1u << 20;  ///< first size of that buffer (it grows when a page needs more)
  /// Before each page's dispatch, grow the buffer to the page's bound (record_words_bound, at most
  /// max_record_words), so that the dispatch never runs twice; off: it grows only after a dispatch that did not fit,
  /// which then runs again.
  bool presize_records = true;

  Status validate() const;  ///< the message names the field
};

enum class PixelState : uint8_t { NoDepth = 0, Inlier = 1, Occluded = 2, Conflict = 3, Near = 4 };
const char* state_name(PixelState s);

/// A hypothesis's part in a cell.
struct CellEntry {
  int32_t hyp = -1;            ///< index into the request's hypotheses
  PixelState state = PixelState::NoDepth;
  uint64_t hue_sum = 0;        ///< sum over the cell's pixels judged by hue of (128 - d_hue8)
  uint64_t gray_sum = 0;       ///< sum over the pixels judged by intensity of (255 - |dI8|)
  bool operator==(const CellEntry&) const = default;
};

struct Cell {
  uint32_t pixels = 0;   ///< grid pixels in the cell
  uint32_t first = 0;    ///< entries [first, first + count) of SceneCells::entries
  uint32_t count = 0;
};

struct SceneCells {
  int stride = 1;                     ///< grid of the observed frame the cells were measured on
  int hypotheses = 0;                 ///< size of the request
  std::vector<uint8_t> photometric;   ///< per hypothesis: f_C from colour (else f_C = 1)
  std::vector<Cell> cells;            ///< sorted by their entry keys (canonical: equal inputs, equal cells)
  std::vector<CellEntry> entries;

  /// f_D * f_C summed over the cell's pixels for an Inlier entry of hypothesis `hyp`.
  double inlier_value(const Cell& c, const CellEntry& e) const {
    return photometric[e.hyp] ? e.hue_sum / 128.0 + e.gray_sum / 255.0 : static_cast<double>(c.pixels);
  }
};

/// The cells with only the entries of the hypotheses that `keep` flags (one flag per hypothesis), and cells that
/// then have equal entries merged; cells left without entries are dropped. Exact (integer sums) and canonical.
SceneCells keep_entries(const SceneCells& cells, const std::vector<uint8_t>& keep);

/// Which hypotheses' entries the cells keep, decided from the measured evidence (request order) once it is known
/// and before the cells are built. The others' entries are left out of every pixel -- the cells are those of all
/// hypotheses with the left-out entries removed and cells that then have equal entries merged -- so a caller
/// that removes them afterwards anyway (keep_entries in verify/scene.cpp: hypotheses rejected on their own are
/// never members) gets the same cells for a fraction of the work: frame 2 of the YCB-V sample keeps 74 k of
/// 623 k entries in its last explaining-away round. An empty function keeps every hypothesis.
using CellsKeep = std::function<std::vector<uint8_t>(const std::vector<HypothesisEvidence>&)>;

/// Per-hypothesis evidence and the frame's scene cells, measured together.
struct SceneEvidence {
  std::vector<HypothesisEvidence> evidence;
  SceneCells cells;
};

/// Hypothesis h's box for the near test, in float (camera frame): p in box iff |rows . (p - centre)| <= half.
struct NearBox {
  float rows[3][3];   ///< box axes as rows (R_cam_box transposed)
  float centre[3];    ///< [m]
  float half[3];      ///< half extents + margin [m]
};
NearBox make_near_box(const RenderModel& model, const Pose& T_cam_model, float margin_m);
bool near_box_contains(const NearBox& b, const float p[3]);
/// |((n0 p0 + n1 p1) + n2 p2) + d| < tolerance, in float.
bool on_plane(const ComposeParams& c, const float p[3]);
/// The observed point at grid pixel (u, v) with depth z, in the float order of the header.
void observed_point(const Camera& grid_camera, int u, int v, float z, float out[3]);

/// Accumulates pixels into canonical cells.
class CellBuilder {
 public:
  struct PixelEntry {
    int32_t hyp;
    PixelState state;
    float depth;        ///< rendered depth (covered states), ignored for Near
    uint32_t hue = 0;   ///< this pixel's 128 - d_hue8, when judged by hue
    uint32_t gray = 0;  ///< this pixel's 255 - |dI8|, when judged by intensity
  };
  /// One pixel's entries in any order (sorted here: covered by (depth, hyp), then Near by hyp).
  void add_pixel(std::vector<PixelEntry>& entries);
  /// Adds a whole single-entry cell (count pixels with the given sums); ignored when count is 0.
  void add_single(int32_t hyp, PixelState state, uint32_t pixels, uint64_t hue_sum, uint64_t gray_sum);
  /// Adds every cell of `other` (built from other pixels of the same frame) to this one.
  void merge(CellBuilder&& other);
  SceneCells finish(int stride, std::vector<uint8_t> photometric);

 private:
  /// Cell k holds key words keys_[off, off + len) -- hyp << 3 | state per entry, in the pixel's order -- and its
  /// entries entries_[off, off + len). Cells are found by the key's hash in an open-addressing table.
  struct Slot {
    uint64_t hash;
    uint32_t off, len, pixels;
  };
  uint32_t cell_for(const std::vector<PixelEntry>& sorted);
  uint32_t find_or_add(const uint32_t* key, uint32_t len, uint64_t hash);
  bool same_key(uint32_t cell, const uint32_t* key, uint32_t len) const;
  std::vector<Slot> cells_;
  std::vector<uint32_t> keys_;
  std::vector<CellEntry> entries_;
  std::vector<uint32_t> table_;      ///< cell + 1 per slot, 0: empty; size a power of two
  std::vector<uint32_t> key_;        ///< scratch
  uint32_t last_cell_ = UINT32_MAX;  ///< the previous pixel's cell (neighbours often share it)
};

/// CPU classification of grid pixel (u, v) for hypothesis `hyp` (its tile and near box): false when the pixel has
/// no entry for it. d_obs and p are the observed depth and point there (observed_point).
bool pixel_entry(const ObservedFrame& obs, const TileRender& tile, const NearBox& box, int hyp, bool photometric,
                 uint32_t min_sat8, const EvidenceParams& evidence, const ComposeParams& compose, int u, int v,
                 float d_obs, const float p[3], CellBuilder::PixelEntry& entry);

/// CPU reference: the cells of `hyps` from their tiles (any renderer, one tile per hypothesis in request order)
/// against `observed`, every pixel composed here. With `keep` (one flag per hypothesis), only the flagged
/// hypotheses' entries (CellsKeep).
Result<SceneCells> build_cells(const ObservedFrame& observed, const std::vector<TileRender>& tiles,
                               const std::vector<Hypothesis>& hyps, const RenderModelLibrary& models,
                               const EvidenceParams& evidence, const ComposeParams& compose,
                               const std::vector<uint8_t>* keep = nullptr);

/// The GPU path's reduction: single-entry cells from the evidence counters minus the recorded entries, the rest
/// from the records (merged by pixel: a group split over atlas pages records every pixel, in parts). Record layout (32-bit words): pixel index, n, then per entry
/// (hyp | state << 24 | kind << 28, value, depth bits), kind 0 = no colour value, 1 = hue, 2 = intensity.
/// With `keep`, only the flagged hypotheses' entries (CellsKeep); every record is still checked.
Result<SceneCells> build_cells_from_records(int stride, const std::vector<HypothesisEvidence>& evidence,
                                            const std::vector<uint32_t>& near_single_px,
                                            const uint32_t* records, size_t words,
                                            const std::vector<uint8_t>* keep = nullptr);

}  // namespace hvs
