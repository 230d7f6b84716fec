#include "render/gpu_compose.hpp"

#include <algorithm>
#include <cstring>
#include <string>

#include "render/gpu_compute.hpp"
#include "shaders/compose.comp.spv.h"

namespace hvs::gpu {
namespace {

// std430 layout of shaders/compose.comp.
struct ComposeTile {
  int32_t atlas_roi[4];
  int32_t size[4];   // w, h, photometric, hypothesis
  float rows[3][4];  // row xyz, centre component
  float half[4];
};
struct ComposePush {
  int32_t frame_w, frame_h;
  float th;
  uint32_t min_sat8;
  float th_per_m2;
  int32_t bin_size, bins_x;
  uint32_t capacity;
  float cx, cy, inv_fx, inv_fy;
  float plane[4];
  float plane_tol;
  int32_t exclude_plane;
  uint32_t min_entries;
};
constexpr int kBindings = 8;
constexpr int kBinSize = 16;                 // grid pixels per bin side

}  // namespace

uint64_t record_words_bound(const std::vector<Rect>& rois, int width, int height, uint32_t min_entries) {
  if (width <= 0 || height <= 0 || rois.empty()) return 0;
  // ROI coverage counts by a 2D difference array over the grid, clipped to it.
  const size_t w1 = static_cast<size_t>(width) + 1;
  std::vector<int32_t> diff(w1 * (static_cast<size_t>(height) + 1), 0);
  for (const Rect& r : rois) {
    const int u0 = std::max(0, r.u0), v0 = std::max(0, r.v0);
    const int u1 = std::min(width, r.u0 + r.width), v1 = std::min(height, r.v0 + r.height);
    if (u0 >= u1 || v0 >= v1) continue;
    diff[v0 * w1 + u0] += 1, diff[v0 * w1 + u1] -= 1, diff[v1 * w1 + u0] -= 1, diff[v1 * w1 + u1] += 1;
  }
  const int32_t least = static_cast<int32_t>(std::max<uint32_t>(1, min_entries));
  uint64_t words = 0;
  std::vector<int32_t> column(w1, 0);  // running sums down each column
  for (int v = 0; v < height; ++v) {
    int32_t row = 0;
    for (int u = 0; u < width; ++u) {
      column[u] += diff[v * w1 + u];
      row += column[u];
      if (row >= least) words += 2 + 3 * static_cast<uint64_t>(row);
    }
  }
  return words;
}

struct ComposePass::Impl {
  const vk::Context& ctx;
  ComputeBindings bind;  // set layout, pipeline layout, pool and the one set
  vk::Pipeline pipe;
  vk::BufferAlloc tiles, bins, records, control;
  ComposePush push{};
  std::vector<int> tile_hyp;  // page tile -> hypothesis
  uint32_t max_words = 0;
  uint32_t groups_x = 0, groups_y = 0;
  bool empty = true;

  explicit Impl(const vk::Context& c) : ctx(c) {}

  Status ensure(vk::BufferAlloc& buf, VkDeviceSize bytes) {
    bytes = std::max<VkDeviceSize>(bytes, 256);
    if (buf.buffer && buf.size >= bytes) return {};
    auto b = ctx.create_buffer(bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, true);
    if (!b) return b.error();
    buf = std::move(b).value();
    return {};
  }

  Status init() {
    VkDevice dev = ctx.device();
    auto cb = make_compute_bindings(dev, 2, kBindings - 2, sizeof(ComposePush), "compose");
    if (!cb) return cb.error();
    bind = std::move(cb).value();
    auto p = make_compute_pipeline(dev, bind.layout, hvs_compose_comp, sizeof(hvs_compose_comp), "compose");
    if (!p) return p.error();
    pipe = std::move(p).value();
    return {};
  }

  void write_set(const RendererState& st, const vk::BufferAlloc& obs_depth, const vk::BufferAlloc& obs_hsv) {
    write_compute_set(ctx.device(), bind.set, {st.att_depth.view, st.att_hsv.view},
                      {obs_depth.buffer, obs_hsv.buffer, tiles.buffer, bins.buffer, records.buffer, control.buffer});
  }

  void reset_control() {
    std::memset(control.mapped, 0, (1 + tile_hyp.size()) * 4);
    ctx.flush(control);
  }
};

ComposePass::ComposePass(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ComposePass::~ComposePass() = default;

Result<std::unique_ptr<ComposePass>> ComposePass::create(const vk::Context& ctx) {
  auto impl = std::make_unique<Impl>(ctx);
  if (Status s = impl->init(); !s) return s.error();
  return std::unique_ptr<ComposePass>(new ComposePass(std::move(impl)));
}

Status ComposePass::prepare(const ObservedFrame& obs, const std::vector<Placement>& page,
                            const std::vector<Hypothesis>& hyps, const std::vector<uint8_t>& photometric,
                            const EvidenceParams& evidence, const ComposeParams& compose, const RendererState& st,
                            const vk::BufferAlloc& obs_depth, const vk::BufferAlloc& obs_hsv, bool record_all) {
  Impl& im = *impl_;
  const Camera& cam = obs.camera;
  im.max_words = compose.max_record_words;
  if (!im.records.buffer || im.records.size / 4 < compose.initial_record_words) {
    im.records = {};
    if (Status s = im.ensure(im.records, VkDeviceSize{compose.initial_record_words} * 4); !s) return s;
  }
  if (compose.presize_records && !page.empty()) {
    std::vector<Rect> rois;
    for (const Placement& t : page) rois.push_back(t.roi);
    const uint64_t bound = record_words_bound(rois, cam.width, cam.height, record_all ? 1 : 2);
    const uint64_t words = std::min<uint64_t>(bound, compose.max_record_words);
    // Without memory for the whole bound the buffer stays as it is: the dispatch then tells what it needs.
    if (im.records.size / 4 < words) (void)im.ensure(im.records, VkDeviceSize{words} * 4);
  }
  im.tile_hyp.clear();
  std::vector<ComposeTile> table;
  table.reserve(page.size());
  const int bx = (cam.width + kBinSize - 1) / kBinSize, by = (cam.height + kBinSize - 1) / kBinSize;
  std::vector<std::vector<uint32_t>> bin_lists(static_cast<size_t>(bx) * by);
  for (const Placement& t : page) {
    const NearBox b = make_near_box(*t.model, hyps[t.hyp].T_cam_model, compose.clutter_margin_m);
    ComposeTile e{};
    e.atlas_roi[0] = t.x, e.atlas_roi[1] = t.y, e.atlas_roi[2] = t.roi.u0, e.atlas_roi[3] = t.roi.v0;
    e.size[0] = t.roi.width, e.size[1] = t.roi.height, e.size[2] = photometric[t.hyp], e.size[3] = t.hyp;
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) e.rows[r][k] = b.rows[r][k];
      e.rows[r][3] = b.centre[r];
      e.half[r] = b.half[r];
    }
    const uint32_t index = static_cast<uint32_t>(table.size());
    table.push_back(e);
    im.tile_hyp.push_back(t.hyp);
    for (int y = t.roi.v0 / kBinSize; y <= (t.roi.v0 + t.roi.height - 1) / kBinSize; ++y)
      for (int x = t.roi.u0 / kBinSize; x <= (t.roi.u0 + t.roi.width - 1) / kBinSize; ++x)
        bin_lists[static_cast<size_t>(y) * bx + x].push_back(index);
  }
  std::vector<uint32_t> bins(bin_lists.size() + 1);
  uint32_t at = static_cast<uint32_t>(bins.size());
  for (size_t i = 0; i < bin_lists.size(); ++i) {
    bins[i] = at;
    at += static_cast<uint32_t>(bin_lists[i].size());
  }
  bins.back() = at;
  for (const auto& l : bin_lists) bins.insert(bins.end(), l.begin(), l.end());

  if (Status s = im.ensure(im.tiles, table.size() * sizeof(ComposeTile)); !s) return s;
  if (Status s = im.ensure(im.bins, bins.size() * 4); !s) return s;
  if (Status s = im.ensure(im.control, (1 + table.size()) * 4); !s) return s;
  if (!table.empty()) std::memcpy(im.tiles.mapped, table.data(), table.size() * sizeof(ComposeTile));
  std::memcpy(im.bins.mapped, bins.data(), bins.size() * 4);
  im.ctx.flush(im.tiles);
  im.ctx.flush(im.bins);
  im.reset_control();
  im.write_set(st, obs_depth, obs_hsv);

  im.push = {cam.width,
             cam.height,
             evidence.depth_inlier_m,
             min_saturation8(evidence.min_saturation),
             evidence.depth_inlier_per_m2,
             kBinSize,
             bx,
             static_cast<uint32_t>(im.records.size / 4),
             static_cast<float>(cam.cx),
             static_cast<float>(cam.cy),
             static_cast<float>(1.0 / cam.fx),
             static_cast<float>(1.0 / cam.fy),
             {compose.plane[0], compose.plane[1], compose.plane[2], compose.plane[3]},
             compose.plane_tolerance_m,
             compose.exclude_plane ? 1 : 0,
             record_all ? 1u : 2u};
  im.groups_x = static_cast<uint32_t>((cam.width + 7) / 8);
  im.groups_y = static_cast<uint32_t>((cam.height + 7) / 8);
  im.empty = table.empty();
  return {};
}

void ComposePass::record(VkCommandBuffer cb) {
  Impl& im = *impl_;
  if (im.empty) return;
  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, im.bind.layout, 0, 1, &im.bind.set, 0, nullptr);
  vkCmdPushConstants(cb, im.bind.layout, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(ComposePush), &im.push);
  vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, im.pipe);
  vkCmdDispatch(cb, im.groups_x, im.groups_y, 1);
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
  vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0,
                       nullptr);
}

Result<bool> ComposePass::collect(std::vector<uint32_t>& records, std::vector<uint32_t>& near_single) {
  Impl& im = *impl_;
  if (im.empty) return true;
  im.ctx.invalidate(im.control);
  const auto* c = static_cast<const uint32_t*>(im.control.mapped);
  const uint32_t used = c[0];
  if (used > im.push.capacity) {
    if (used > im.max_words)
      return Error{"scene composition needs " + std::to_string(used) + " record words, more than max_record_words " +
                   std::to_string(im.max_words) + " (ComposeParams); fewer overlapping hypotheses or a pixel stride"};
    if (Status s = im.ensure(im.records, VkDeviceSize{used} * 4 + VkDeviceSize{used} * 2); !s) return s.error();
    im.push.capacity = static_cast<uint32_t>(std::min<VkDeviceSize>(im.records.size / 4, 0xFFFFFFFFu));
    im.reset_control();
    // the descriptor must point at the new buffer: rewrite only the records binding
    VkDescriptorBufferInfo info{im.records.buffer, 0, VK_WHOLE_SIZE};
    VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    w.dstSet = im.bind.set;
    w.dstBinding = 6;
    w.descriptorCount = 1;
    w.descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    w.pBufferInfo = &info;
    vkUpdateDescriptorSets(im.ctx.device(), 1, &w, 0, nullptr);
    return false;
  }
  for (size_t t = 0; t < im.tile_hyp.size(); ++t) near_single[im.tile_hyp[t]] += c[1 + t];
  im.ctx.invalidate(im.records);
  const auto* r = static_cast<const uint32_t*>(im.records.mapped);
  records.insert(records.end(), r, r + used);
  return true;
}

}  // namespace hvs::gpu
