#include "render/scene_cells.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <map>
#include <numeric>
#include <string>

#include "core/parallel.hpp"
#include "render/hsv.hpp"

namespace hvs {
namespace {

Rgba8 tile_hsv(const TileRender& tile, int iu, int iv) {
  if (!tile.hsv.empty()) return tile.hsv.at(iu, iv);
  const Rgba8 c = tile.color.at(iu, iv);
  if (c.a == 0) return Rgba8{};
  return hsv8(Rgb8{c.r, c.g, c.b});
}

bool entry_less(const CellBuilder::PixelEntry& a, const CellBuilder::PixelEntry& b) {
  const bool na = a.state == PixelState::Near, nb = b.state == PixelState::Near;
  if (na != nb) return nb;  // covered entries first
  if (!na && a.depth != b.depth) return a.depth < b.depth;
  return a.hyp < b.hyp;
}

}  // namespace

const char* state_name(PixelState s) {
  switch (s) {
    case PixelState::NoDepth: return "no_depth";
    case PixelState::Inlier: return "inlier";
    case PixelState::Occluded: return "occluded";
    case PixelState::Conflict: return "conflict";
    case PixelState::Near: return "near";
  }
  return "?";
}

Status ComposeParams::validate() const {
  if (!(clutter_margin_m >= 0) || !std::isfinite(clutter_margin_m))
    return Error{"ComposeParams: clutter_margin_m must be finite and >= 0 (got " + std::to_string(clutter_margin_m) +
                 ")"};
  for (float x : plane)
    if (!std::isfinite(x)) return Error{"ComposeParams: plane must be finite"};
  if (!(plane_tolerance_m >= 0) || !std::isfinite(plane_tolerance_m))
    return Error{"ComposeParams: plane_tolerance_m must be finite and >= 0"};
  if (max_record_words < 1024)
    return Error{"ComposeParams: max_record_words must be >= 1024 (got " + std::to_string(max_record_words) + ")"};
  if (initial_record_words < 64 || initial_record_words > max_record_words)
    return Error{"ComposeParams: initial_record_words must be in [64, max_record_words] (got " +
                 std::to_string(initial_record_words) + ")"};
  return {};
}

NearBox make_near_box(const RenderModel& model, const Pose& T, float margin_m) {
  NearBox b;
  const Eigen::Matrix3d axes = T.R * model.obb.axes;
  const Eigen::Vector3d c = T * model.obb.center;
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) b.rows[r][k] = static_cast<float>(axes(k, r));
    b.centre[r] = static_cast<float>(c(r));
    b.half[r] = static_cast<float>(model.obb.half_extents(r)) + margin_m;
  }
  return b;
}

bool near_box_contains(const NearBox& b, const float p[3]) {
  const float d0 = p[0] - b.centre[0], d1 = p[1] - b.centre[1], d2 = p[2] - b.centre[2];
  for (int r = 0; r < 3; ++r) {
    const float a = b.rows[r][0] * d0;
    const float ab = a + b.rows[r][1] * d1;
    const float q = ab + b.rows[r][2] * d2;
    if (!(std::abs(q) <= b.half[r])) return false;
  }
  return true;
}

bool on_plane(const ComposeParams& c, const float p[3]) {
  const float a = c.plane[0] * p[0];
  const float ab = a + c.plane[1] * p[1];
  const float abc = ab + c.plane[2] * p[2];
  const float q = abc + c.plane[3];
  return std::abs(q) < c.plane_tolerance_m;
}

void observed_point(const Camera& cam, int u, int v, float z, float out[3]) {
  const float inv_fx = static_cast<float>(1.0 / cam.fx), inv_fy = static_cast<float>(1.0 / cam.fy);
  const float cx = static_cast<float>(cam.cx), cy = static_cast<float>(cam.cy);
  const float x = (static_cast<float>(u) - cx) * inv_fx;
  const float y = (static_cast<float>(v) - cy) * inv_fy;
  out[0] = x * z;
  out[1] = y * z;
  out[2] = z;
}

namespace {

uint64_t key_hash(const uint32_t* key, uint32_t len) {
  uint64_t h = 0x9E3779B97F4A7C15ull ^ len;
  for (uint32_t i = 0; i < len; ++i) {
    h ^= key[i];
    h *= 0xFF51AFD7ED558CCDull;
    h ^= h >> 32;
  }
  return h;
}

}  // namespace

bool CellBuilder::same_key(uint32_t cell, const uint32_t* key, uint32_t len) const {
  const Slot& c = cells_[cell];
  return c.len == len && std::memcmp(keys_.data() + c.off, key, sizeof(uint32_t) * len) == 0;
}

uint32_t CellBuilder::find_or_add(const uint32_t* key, uint32_t len, uint64_t hash) {
  if (2 * (cells_.size() + 1) > table_.size()) {  // keep the table at most half full
    table_.assign(std::max<size_t>(1024, 2 * table_.size()), 0);
    const size_t mask = table_.size() - 1;
    for (uint32_t k = 0; k < cells_.size(); ++k) {
      size_t i = cells_[k].hash & mask;
      while (table_[i] != 0) i = (i + 1) & mask;
      table_[i] = k + 1;
    }
  }
  const size_t mask = table_.size() - 1;
  size_t i = hash & mask;
  for (; table_[i] != 0; i = (i + 1) & mask) {
    const uint32_t k = table_[i] - 1;
    if (cells_[k].hash == hash && same_key(k, key, len)) return k;
  }
  const uint32_t k = static_cast<uint32_t>(cells_.size());
  cells_.push_back({hash, static_cast<uint32_t>(keys_.size()), len, 0});
  keys_.insert(keys_.end(), key, key + len);
  for (uint32_t j = 0; j < len; ++j)
    entries_.push_back({static_cast<int32_t>(key[j] >> 3), static_cast<PixelState>(key[j] & 7u), 0, 0});
  table_[i] = k + 1;
  return k;
}

uint32_t CellBuilder::cell_for(const std::vector<PixelEntry>& sorted) {
  key_.clear();
  for (const PixelEntry& e : sorted) key_.push_back(static_cast<uint32_t>(e.hyp) << 3 | static_cast<uint32_t>(e.state));
  const uint32_t len = static_cast<uint32_t>(key_.size());
  if (last_cell_ != UINT32_MAX && same_key(last_cell_, key_.data(), len)) return last_cell_;
  last_cell_ = find_or_add(key_.data(), len, key_hash(key_.data(), len));
  return last_cell_;
}

void CellBuilder::merge(CellBuilder&& other) {
  for (const Slot& from : other.cells_) {
    const uint32_t k = find_or_add(other.keys_.data() + from.off, from.len, from.hash);
    Slot& to = cells_[k];
    to.pixels += from.pixels;
    for (uint32_t j = 0; j < from.len; ++j) {
      entries_[to.off + j].hue_sum += other.entries_[from.off + j].hue_sum;
      entries_[to.off + j].gray_sum += other.entries_[from.off + j].gray_sum;
    }
  }
  other = CellBuilder{};
}

void CellBuilder::add_pixel(std::vector<PixelEntry>& entries) {
  if (entries.empty()) return;
  std::sort(entries.begin(), entries.end(), entry_less);
  Slot& c = cells_[cell_for(entries)];
  ++c.pixels;
  CellEntry* e = entries_.data() + c.off;
  for (size_t k = 0; k < entries.size(); ++k) {
    e[k].hue_sum += entries[k].hue;
    e[k].gray_sum += entries[k].gray;
  }
}

void CellBuilder::add_single(int32_t hyp, PixelState state, uint32_t pixels, uint64_t hue_sum, uint64_t gray_sum) {
  if (pixels == 0) return;
  std::vector<PixelEntry> one{{hyp, state, 0.0f, 0, 0}};
  Slot& c = cells_[cell_for(one)];
  c.pixels += pixels;
  entries_[c.off].hue_sum += hue_sum;
  entries_[c.off].gray_sum += gray_sum;
}

SceneCells CellBuilder::finish(int stride, std::vector<uint8_t> photometric) {
  // Canonical order: the keys compared as byte strings (the words' bytes in memory order).
  std::vector<uint32_t> order(cells_.size());
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
    const Slot &x = cells_[a], &y = cells_[b];
    const int c = std::memcmp(keys_.data() + x.off, keys_.data() + y.off, sizeof(uint32_t) * std::min(x.len, y.len));
    return c != 0 ? c < 0 : x.len < y.len;
  });
  SceneCells out;
  out.stride = stride;
  out.hypotheses = static_cast<int>(photometric.size());
  out.photometric = std::move(photometric);
  out.cells.reserve(cells_.size());
  out.entries.reserve(entries_.size());
  for (uint32_t i : order) {
    const Slot& c = cells_[i];
    if (c.pixels == 0) continue;
    out.cells.push_back({c.pixels, static_cast<uint32_t>(out.entries.size()), c.len});
    out.entries.insert(out.entries.end(), entries_.begin() + c.off, entries_.begin() + c.off + c.len);
  }
  *this = CellBuilder{};
  return out;
}

bool pixel_entry(const ObservedFrame& obs, const TileRender& t, const NearBox& box, int hyp, bool photometric,
                 uint32_t min_sat8, const EvidenceParams& evidence, const ComposeParams& compose, int u, int v,
                 float d_obs, const float p[3], CellBuilder::PixelEntry& e) {
  if (t.roi.empty() || u < t.roi.u0 || u >= t.roi.u0 + t.roi.width || v < t.roi.v0 || v >= t.roi.v0 + t.roi.height)
    return false;
  const int iu = u - t.roi.u0, iv = v - t.roi.v0;
  if (!t.covered(iu, iv)) {
    if (!(d_obs > 0.0f && near_box_contains(box, p))) return false;
    if (compose.exclude_plane && on_plane(compose, p)) return false;
    e = {hyp, PixelState::Near, 0.0f, 0, 0};
    return true;
  }
  const float d_hyp = t.depth.at(iu, iv);
  e = {hyp, PixelState::NoDepth, d_hyp, 0, 0};
  if (d_obs == 0.0f) return true;
  const float diff = d_obs - d_hyp;
  if (!(std::abs(diff) < depth_tolerance(evidence, d_hyp))) {
    e.state = diff < 0 ? PixelState::Occluded : PixelState::Conflict;
    return true;
  }
  e.state = PixelState::Inlier;
  if (!photometric) return true;
  const Rgba8 h = tile_hsv(t, iu, iv), o = obs.hsv.at(u, v);
  if (h.g >= min_sat8 && o.g >= min_sat8) {
    const int d = std::abs(static_cast<int>(h.r) - static_cast<int>(o.r));
    e.hue = static_cast<uint32_t>(128 - std::min(d, 256 - d));
  } else {
    e.gray = static_cast<uint32_t>(255 - std::abs(static_cast<int>(h.b) - static_cast<int>(o.b)));
  }
  return true;
}

Result<SceneCells> build_cells(const ObservedFrame& obs, const std::vector<TileRender>& tiles,
                               const std::vector<Hypothesis>& hyps, const RenderModelLibrary& models,
                               const EvidenceParams& evidence, const ComposeParams& compose,
                               const std::vector<uint8_t>* keep) {
  if (Status s = compose.validate(); !s) return s.error();
  if (tiles.size() != hyps.size())
    return Error{"build_cells: " + std::to_string(tiles.size()) + " tiles for " + std::to_string(hyps.size()) +
                 " hypotheses"};
  if (keep && keep->size() != hyps.size())
    return Error{"build_cells: " + std::to_string(keep->size()) + " keep flags for " + std::to_string(hyps.size()) +
                 " hypotheses"};
  const int W = obs.depth.width, H = obs.depth.height;
  const uint32_t min_sat8 = min_saturation8(evidence.min_saturation);
  std::vector<uint8_t> photometric(hyps.size(), 0);
  std::vector<NearBox> boxes(hyps.size());
  std::vector<int> live;
  for (size_t i = 0; i < hyps.size(); ++i) {
    const RenderModel* m = models.find(hyps[i].model_id);
    if (!m) return Error{"hypothesis " + std::to_string(i) + ": unknown model id " + std::to_string(hyps[i].model_id)};
    photometric[i] = m->photometric && obs.has_color;
    boxes[i] = make_near_box(*m, hyps[i].T_cam_model, compose.clutter_margin_m);
    const Rect& r = tiles[i].roi;
    if (r.empty()) continue;
    const Image<Rgba8>& cover = tiles[i].coverage();
    if (r.u0 < 0 || r.v0 < 0 || r.u0 + r.width > W || r.v0 + r.height > H || tiles[i].depth.width != r.width ||
        tiles[i].depth.height != r.height || cover.width != r.width || cover.height != r.height)
      return Error{"build_cells: tile " + std::to_string(i) + " does not match its ROI or the frame"};
    if (keep && !(*keep)[i]) continue;  // no entries: as if removed from every pixel afterwards
    live.push_back(static_cast<int>(i));
  }
  // Rows in contiguous blocks, one builder per thread, merged at the end (the cells are canonical: the same
  // whatever the split). In each row, every tile that spans it visits its own columns only.
  const int blocks = std::min(static_cast<int>(std::min<size_t>(worker_count(), 8)), std::max(1, H / 16));
  std::vector<CellBuilder> builders(blocks);
  parallel_ranges(static_cast<size_t>(H), static_cast<size_t>(blocks), [&](size_t block, size_t v_first, size_t v_last) {
    CellBuilder& builder = builders[block];
    const int v_begin = static_cast<int>(v_first), v_end = static_cast<int>(v_last);
    std::vector<std::vector<CellBuilder::PixelEntry>> column(W);
    std::vector<float> points(3 * static_cast<size_t>(W));
    std::vector<int> row_tiles;
    for (int v = v_begin; v < v_end; ++v) {
      row_tiles.clear();
      int u_lo = W, u_hi = 0;
      for (int i : live)
        if (v >= tiles[i].roi.v0 && v < tiles[i].roi.v0 + tiles[i].roi.height) {
          row_tiles.push_back(i);
          u_lo = std::min(u_lo, tiles[i].roi.u0);
          u_hi = std::max(u_hi, tiles[i].roi.u0 + tiles[i].roi.width);
        }
      if (row_tiles.empty()) continue;
      for (int u = u_lo; u < u_hi; ++u) observed_point(obs.camera, u, v, obs.depth.at(u, v), &points[3 * u]);
      for (int i : row_tiles) {
        const Rect& r = tiles[i].roi;
        for (int u = r.u0; u < r.u0 + r.width; ++u) {
          CellBuilder::PixelEntry e;
          if (pixel_entry(obs, tiles[i], boxes[i], i, photometric[i], min_sat8, evidence, compose, u, v,
                          obs.depth.at(u, v), &points[3 * u], e))
            column[u].push_back(e);
        }
      }
      for (int u = u_lo; u < u_hi; ++u) {
        builder.add_pixel(column[u]);
        column[u].clear();
      }
    }
  });
  for (int b = 1; b < blocks; ++b) builders[0].merge(std::move(builders[b]));
  return builders[0].finish(obs.stride, std::move(photometric));
}

SceneCells keep_entries(const SceneCells& in, const std::vector<uint8_t>& keep) {
  std::map<std::string, uint32_t> index;
  std::vector<Cell> cells;
  std::vector<std::vector<CellEntry>> entries;
  std::string key;
  std::vector<CellEntry> kept;
  for (const Cell& c : in.cells) {
    key.clear();
    kept.clear();
    for (uint32_t k = 0; k < c.count; ++k) {
      const CellEntry& e = in.entries[c.first + k];
      if (!keep[e.hyp]) continue;
      kept.push_back(e);
      const uint32_t w = static_cast<uint32_t>(e.hyp) << 3 | static_cast<uint32_t>(e.state);
      key.append(reinterpret_cast<const char*>(&w), sizeof w);
    }
    if (kept.empty()) continue;
    auto [it, fresh] = index.try_emplace(key, static_cast<uint32_t>(cells.size()));
    if (fresh) {
      cells.push_back({0, 0, static_cast<uint32_t>(kept.size())});
      entries.push_back(kept);
      for (CellEntry& e : entries.back()) e.hue_sum = e.gray_sum = 0;
    }
    cells[it->second].pixels += c.pixels;
    for (size_t k = 0; k < kept.size(); ++k) {
      entries[it->second][k].hue_sum += kept[k].hue_sum;
      entries[it->second][k].gray_sum += kept[k].gray_sum;
    }
  }
  SceneCells out;
  out.stride = in.stride;
  out.hypotheses = in.hypotheses;
  out.photometric = in.photometric;
  for (const auto& [k, i] : index) {  // key order: canonical
    Cell c = cells[i];
    c.first = static_cast<uint32_t>(out.entries.size());
    out.cells.push_back(c);
    out.entries.insert(out.entries.end(), entries[i].begin(), entries[i].end());
  }
  return out;
}

Result<SceneCells> build_cells_from_records(int stride, const std::vector<HypothesisEvidence>& evidence,
                                            const std::vector<uint32_t>& near_single_px, const uint32_t* rec,
                                            size_t words, const std::vector<uint8_t>* keep) {
  const size_t n = evidence.size();
  if (near_single_px.size() != n)
    return Error{"build_cells_from_records: " + std::to_string(near_single_px.size()) + " near counters for " +
                 std::to_string(n) + " hypotheses"};
  if (keep && keep->size() != n)
    return Error{"build_cells_from_records: " + std::to_string(keep->size()) + " keep flags for " +
                 std::to_string(n) + " hypotheses"};
  auto kept = [&](size_t h) { return !keep || (*keep)[h]; };
  // Per hypothesis and state: pixels and sums that lie in multi-entry pixels.
  struct Multi {
    uint64_t px[5] = {0, 0, 0, 0, 0};
    uint64_t hue = 0, gray = 0;
  };
  std::vector<Multi> multi(n);
  // Records by pixel: one pixel may have records from several pages (a group split over pages).
  std::vector<std::pair<uint32_t, size_t>> order;  // (pixel, word offset)
  size_t k = 0;
  while (k < words) {
    if (k + 2 > words) return Error{"scene records truncated at word " + std::to_string(k)};
    const uint32_t count = rec[k + 1];
    if (count < 1 || k + 2 + 3 * size_t{count} > words)
      return Error{"scene record at word " + std::to_string(k) + " has a bad entry count " + std::to_string(count)};
    order.emplace_back(rec[k], k);
    k += 2 + 3 * size_t{count};
  }
  std::stable_sort(order.begin(), order.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  CellBuilder builder;
  std::vector<CellBuilder::PixelEntry> px;
  for (size_t r = 0; r < order.size();) {
    px.clear();
    const uint32_t pixel = order[r].first;
    for (; r < order.size() && order[r].first == pixel; ++r) {
      const size_t at = order[r].second;
      const uint32_t count = rec[at + 1];
      for (uint32_t j = 0; j < count; ++j) {
        const uint32_t* w = rec + at + 2 + 3 * j;
        const uint32_t hyp = w[0] & 0xFFFFFFu, state = (w[0] >> 24) & 7u, kind = w[0] >> 28;
        if (hyp >= n || state > 4 || kind > 2)
          return Error{"scene record at word " + std::to_string(at) + " names hypothesis " + std::to_string(hyp) +
                       " state " + std::to_string(state)};
        CellBuilder::PixelEntry e{static_cast<int32_t>(hyp), static_cast<PixelState>(state), 0.0f, 0, 0};
        std::memcpy(&e.depth, &w[2], sizeof(float));
        if (kind == 1) e.hue = w[1];
        if (kind == 2) e.gray = w[1];
        Multi& m = multi[hyp];
        ++m.px[state];
        m.hue += e.hue;
        m.gray += e.gray;
        if (kept(hyp)) px.push_back(e);
      }
    }
    builder.add_pixel(px);
  }
  std::vector<uint8_t> photometric(n);
  for (size_t h = 0; h < n; ++h) {
    const HypothesisEvidence& e = evidence[h];
    photometric[h] = e.photometric;
    const Multi& m = multi[h];
    const uint64_t hue = static_cast<uint64_t>(std::llround(e.hue_sum * 128.0));
    const uint64_t gray = static_cast<uint64_t>(std::llround(e.gray_sum * 255.0));
    const uint64_t totals[4] = {e.no_depth_px, e.inlier_px, e.occluded_px, e.conflict_px};
    for (int s = 0; s < 4; ++s)
      if (m.px[s] > totals[s])
        return Error{"scene records give hypothesis " + std::to_string(h) + " more " +
                     state_name(static_cast<PixelState>(s)) + " pixels than its evidence"};
    if (m.hue > hue || m.gray > gray)
      return Error{"scene records give hypothesis " + std::to_string(h) + " more colour than its evidence"};
    if (!kept(h)) continue;
    for (int s = 0; s < 4; ++s) {
      const bool inl = s == static_cast<int>(PixelState::Inlier);
      builder.add_single(static_cast<int32_t>(h), static_cast<PixelState>(s), static_cast<uint32_t>(totals[s] - m.px[s]),
                         inl ? hue - m.hue : 0, inl ? gray - m.gray : 0);
    }
    builder.add_single(static_cast<int32_t>(h), PixelState::Near, near_single_px[h], 0, 0);
  }
  return builder.finish(stride, std::move(photometric));
}

}  // namespace hvs
