#include "render/gpu_scorer.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "render/gpu_compose.hpp"
#include "render/gpu_compute.hpp"
#include "render/gpu_renderer_impl.hpp"
#include "shaders/evidence.comp.spv.h"
#include "shaders/sites.comp.spv.h"

namespace hvs {
namespace {

// Layouts shared with shaders/evidence.comp and shaders/sites.comp (std430).
struct TileEntry {
  int32_t atlas_roi[4];  // atlas x, y, frame u0, v0
  int32_t size[4];       // w, h, photometric, 0
};
struct SiteEntry {
  int32_t uv_tile[4];  // u, v, tile index, in_front
  float z[4];
};
struct ScorePush {
  int32_t frame_w, frame_h;
  float th;
  uint32_t min_sat8;
  int32_t ncc_window;
  float site_depth;
  int32_t n_tiles, n_sites;
  float th_per_m2;
  uint32_t hue_agree8;  // shaders/evidence.comp only; sites.comp declares the fields before it
};
constexpr int kCountersPerTile = 10;
constexpr int kWordsPerSite = 8;
constexpr int kBindings = 8;

SiteVisibility visibility_from(uint32_t code) {
  switch (code) {
    case 0: return SiteVisibility::Visible;
    case 2: return SiteVisibility::SelfOccluded;
    case 3: return SiteVisibility::Occluded;
    case 4: return SiteVisibility::NoDepth;
    default: return SiteVisibility::OutsideFrame;
  }
}

}  // namespace

struct GpuScorer::Impl {
  const vk::Context& ctx;
  EvidenceParams params;
  gpu::ComputeBindings bind;  // set layout, pipeline layout, pool and the one set
  vk::Pipeline evidence_pipe, sites_pipe;
  vk::BufferAlloc obs_depth, obs_hsv, tiles, sites, counters, site_out;  // host-visible
  vk::BufferAlloc readback;   // host composition: the pages' depth and hsv planes (host-visible)
  bool host_compose = false;  // GpuRendererOptions::compose_on, resolved for the device
  std::unique_ptr<gpu::ComposePass> compose;  // created on the first scene request
  // The pages' composition records on the host, kept between requests: a fresh vector of a frame's records
  // (3.65 M words in YCB-V frame 2's last round) costs a page fault per 4 KiB again on every request.
  std::vector<uint32_t> records;
  // Host composition: the tiles' planes copied out of the readback buffer, kept between requests for the same
  // reason (their images are resized in place), while they take no more than the readback buffer itself.
  std::vector<TileRender> host_tiles;

  explicit Impl(const vk::Context& c) : ctx(c) {}

  Status init() {
    VkDevice dev = ctx.device();
    auto cb = gpu::make_compute_bindings(dev, 2, kBindings - 2, sizeof(ScorePush), "scoring");
    if (!cb) return cb.error();
    bind = std::move(cb).value();
    auto e = gpu::make_compute_pipeline(dev, bind.layout, hvs_evidence_comp, sizeof(hvs_evidence_comp), "evidence");
    if (!e) return e.error();
    evidence_pipe = std::move(e).value();
    auto s = gpu::make_compute_pipeline(dev, bind.layout, hvs_sites_comp, sizeof(hvs_sites_comp), "sites");
    if (!s) return s.error();
    sites_pipe = std::move(s).value();
    return {};
  }

  Status ensure(vk::BufferAlloc& buf, VkDeviceSize bytes,
                VkBufferUsageFlags usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT) {
    bytes = std::max<VkDeviceSize>(bytes, 256);
    if (buf.buffer && buf.size >= bytes) return {};
    auto b = ctx.create_buffer(bytes + bytes / 2, usage, true);
    if (!b) return b.error();
    buf = std::move(b).value();
    return {};
  }

  void write_set(const gpu::RendererState& st) {
    gpu::write_compute_set(
        ctx.device(), bind.set, {st.att_depth.view, st.att_hsv.view},
        {obs_depth.buffer, obs_hsv.buffer, tiles.buffer, sites.buffer, counters.buffer, site_out.buffer});
  }

  Status upload_observed(const ObservedFrame& obs) {
    const size_t n = obs.depth.data.size();
    if (Status s = ensure(obs_depth, n * 4); !s) return s;
    if (Status s = ensure(obs_hsv, n * 4); !s) return s;
    std::memcpy(obs_depth.mapped, obs.depth.data.data(), n * 4);
    auto* h = static_cast<uint32_t*>(obs_hsv.mapped);
    for (size_t i = 0; i < n; ++i) {
      const Rgba8 c = obs.has_color ? obs.hsv.data[i] : Rgba8{};
      h[i] = uint32_t(c.r) | uint32_t(c.g) << 8 | uint32_t(c.b) << 16 | uint32_t(c.a) << 24;
    }
    ctx.flush(obs_depth);
    ctx.flush(obs_hsv);
    return {};
  }
};

GpuScorer::~GpuScorer() = default;

Result<std::unique_ptr<GpuScorer>> GpuScorer::create(const vk::Context& context, const RenderModelLibrary& models,
                                                     const RenderParams& render, const EvidenceParams& evidence,
                                                     const GpuRendererOptions& options) {
  if (Status s = evidence.validate(); !s) return s.error();
  auto r = GpuRenderer::create(context, models, render, options);
  if (!r) return r.error();
  std::unique_ptr<GpuScorer> out(new GpuScorer());
  out->renderer_ = std::move(r).value();
  out->impl_ = std::make_unique<Impl>(context);
  out->impl_->params = evidence;
  out->impl_->host_compose =
      options.compose_on == GpuRendererOptions::ComposeOn::Host ||
      (options.compose_on == GpuRendererOptions::ComposeOn::Auto && context.info().type == VK_PHYSICAL_DEVICE_TYPE_CPU);
  if (Status s = out->impl_->init(); !s) return s.error();
  return out;
}

Status GpuScorer::warm_up() {
  const auto& all = renderer_->state().library.all();
  if (all.empty()) return {};
  const RenderModel& m = *all.begin()->second;
  ObservedFrame obs;
  obs.camera = {64, 64, 31.5, 31.5, 64, 64};
  obs.depth = DepthImage(64, 64, 1.0f);
  obs.hsv = Image<Rgba8>(64, 64, Rgba8{0, 128, 128, 255});
  obs.has_color = true;
  // In front of the camera at three bounding radii: about a third of the frame wide.
  const double z = std::max(0.05, 3 * m.bounding_radius);
  const Hypothesis h{m.model_id, Pose{Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, z) - m.obb.center}, 0};
  if (auto scene = score_scene(obs, {h}, ComposeParams{}); !scene) return scene.error();
  if (auto single = score(obs, {h}); !single) return single.error();
  return {};
}

Result<std::vector<HypothesisEvidence>> GpuScorer::score(const ObservedFrame& observed,
                                                         const std::vector<Hypothesis>& hyps) {
  return run(observed, hyps, nullptr, nullptr, {});
}

Result<SceneEvidence> GpuScorer::score_scene(const ObservedFrame& observed, const std::vector<Hypothesis>& hyps,
                                             const ComposeParams& compose, const CellsKeep& keep) {
  if (Status s = compose.validate(); !s) return s.error();
  if (!impl_->compose && !impl_->host_compose) {
    auto c = gpu::ComposePass::create(impl_->ctx);
    if (!c) return c.error();
    impl_->compose = std::move(c).value();
  }
  SceneEvidence out;
  auto ev = run(observed, hyps, &compose, &out.cells, keep);
  if (!ev) return ev.error();
  out.evidence = std::move(ev).value();
  return out;
}

namespace {

/// Pages in which every set of tiles that share a frame pixel lies on one page (scene composition needs all
/// hypotheses that can show at a pixel together). Groups are the connected components of ROI overlap; a group
/// too large for one page is split over pages of its own that record every pixel (`record_all`).
struct ScenePage {
  std::vector<gpu::Placement> tiles;
  bool record_all = false;
};
std::vector<ScenePage> pack_overlap_groups(std::vector<gpu::Placement> placed, int atlas) {
  const size_t n = placed.size();
  std::vector<int> parent(n);
  for (size_t i = 0; i < n; ++i) parent[i] = static_cast<int>(i);
  auto find = [&](int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  std::vector<size_t> by_u(n);
  for (size_t i = 0; i < n; ++i) by_u[i] = i;
  std::sort(by_u.begin(), by_u.end(), [&](size_t a, size_t b) { return placed[a].roi.u0 < placed[b].roi.u0; });
  for (size_t a = 0; a < n; ++a) {  // sweep in u: only tiles that start before this one ends can overlap
    const Rect& ra = placed[by_u[a]].roi;
    for (size_t b = a + 1; b < n && placed[by_u[b]].roi.u0 < ra.u0 + ra.width; ++b) {
      const Rect& rb = placed[by_u[b]].roi;
      if (rb.v0 < ra.v0 + ra.height && ra.v0 < rb.v0 + rb.height)
        parent[find(static_cast<int>(by_u[a]))] = find(static_cast<int>(by_u[b]));
    }
  }
  std::map<int, std::vector<gpu::Placement>> groups;
  for (size_t i = 0; i < n; ++i) groups[find(static_cast<int>(i))].push_back(placed[i]);
  std::vector<ScenePage> pages;
  std::vector<gpu::Placement> current;
  auto flush = [&] {
    if (!current.empty()) pages.push_back({gpu::pack_pages(current, atlas).front(), false});
    current.clear();
  };
  for (auto& [root, g] : groups) {
    std::vector<gpu::Placement> trial = current;
    trial.insert(trial.end(), g.begin(), g.end());
    if (gpu::pack_pages(trial, atlas).size() <= 1) {
      current = std::move(trial);
      continue;
    }
    flush();
    auto alone = gpu::pack_pages(g, atlas);
    if (alone.size() <= 1) {
      current = g;
      continue;
    }
    for (auto& p : alone) pages.push_back({std::move(p), true});
  }
  flush();
  return pages;
}

}  // namespace

Result<std::vector<HypothesisEvidence>> GpuScorer::run(const ObservedFrame& observed,
                                                       const std::vector<Hypothesis>& hyps,
                                                       const ComposeParams* compose, SceneCells* cells,
                                                       const CellsKeep& keep) {
  stats_ = {};
  gpu::RendererState& st = renderer_->state();
  Impl& im = *impl_;
  const Camera& cam = observed.camera;
  if (observed.depth.width != cam.width || observed.depth.height != cam.height)
    return Error{"observed depth is " + std::to_string(observed.depth.width) + "x" +
                 std::to_string(observed.depth.height) + " but the camera says " + std::to_string(cam.width) + "x" +
                 std::to_string(cam.height)};
  auto placed = st.plan(cam, hyps, false);
  if (!placed) return placed.error();
  if (Status s = st.ensure_atlas(std::max({st.options.atlas_size, cam.width, cam.height})); !s) return s.error();
  if (Status s = im.upload_observed(observed); !s) return s.error();

  std::vector<HypothesisEvidence> out(hyps.size());
  for (size_t i = 0; i < hyps.size(); ++i) {
    const RenderModel* m = st.library.find(hyps[i].model_id);
    out[i].photometric = m && m->photometric && observed.has_color;
    if (out[i].photometric) {
      const int n = std::min<int>(static_cast<int>(m->sites.size()), im.params.max_sites);
      out[i].sites.resize(n);
      for (int k = 0; k < n; ++k) {
        const SiteProjection p = project_site(cam, hyps[i].T_cam_model, m->sites[k]);
        out[i].sites[k] = {k, SiteVisibility::OutsideFrame, 0.0f, p.u, p.v};
      }
    }
  }

  ScorePush push{cam.width,
                 cam.height,
                 im.params.depth_inlier_m,
                 min_saturation8(im.params.min_saturation),
                 ncc_window_samples(im.params, observed.stride),
                 im.params.site_depth_m,
                 0,
                 0,
                 im.params.depth_inlier_per_m2,
                 hue_agreement8(im.params.hue_agreement_deg)};
  const bool host = compose && im.host_compose;  // cells by build_cells on the tiles read back
  stats_.composed_on_host = host;
  std::vector<ScenePage> pages;
  if (compose && !host) {
    pages = pack_overlap_groups(std::move(placed).value(), st.atlas_side);
  } else {
    for (auto& p : gpu::pack_pages(std::move(placed).value(), st.atlas_side)) pages.push_back({std::move(p), false});
  }
  std::vector<uint8_t> photometric(hyps.size());
  for (size_t i = 0; i < hyps.size(); ++i) photometric[i] = out[i].photometric;
  std::vector<uint32_t>& records = im.records;
  records.clear();
  std::vector<uint32_t> near_single(compose ? hyps.size() : 0, 0);
  std::vector<TileRender>& host_tiles = im.host_tiles;
  host_tiles.resize(host ? hyps.size() : 0);
  for (size_t i = 0; i < host_tiles.size(); ++i) host_tiles[i].hypothesis = static_cast<int>(i), host_tiles[i].roi = {};
  std::vector<VkDeviceSize> offsets;  // host composition: each tile's depth then hsv plane in the readback buffer
  for (auto& scene_page : pages) {
    std::vector<gpu::Placement>& page = scene_page.tiles;
    auto gms = st.prepare_page(cam, hyps, page, false);
    if (!gms) return gms.error();
    // Tile table and the sites of the page's hypotheses.
    std::vector<TileEntry> tiles(page.size());
    std::vector<SiteEntry> sites;
    std::vector<std::pair<int, int>> site_owner;  // (hypothesis, site)
    for (size_t k = 0; k < page.size(); ++k) {
      const gpu::Placement& t = page[k];
      const bool photo = out[t.hyp].photometric;
      tiles[k] = {{t.x, t.y, t.roi.u0, t.roi.v0}, {t.roi.width, t.roi.height, photo ? 1 : 0, 0}};
      for (const SiteEvidence& se : out[t.hyp].sites) {
        const SiteProjection p = project_site(cam, hyps[t.hyp].T_cam_model, t.model->sites[se.site]);
        sites.push_back({{p.u, p.v, static_cast<int32_t>(k), p.in_front ? 1 : 0}, {p.z, 0, 0, 0}});
        site_owner.emplace_back(t.hyp, se.site);
      }
    }
    if (Status s = im.ensure(im.tiles, tiles.size() * sizeof(TileEntry)); !s) return s.error();
    if (Status s = im.ensure(im.sites, sites.size() * sizeof(SiteEntry)); !s) return s.error();
    if (Status s = im.ensure(im.counters, tiles.size() * kCountersPerTile * 4); !s) return s.error();
    if (Status s = im.ensure(im.site_out, sites.size() * kWordsPerSite * 4); !s) return s.error();
    std::memcpy(im.tiles.mapped, tiles.data(), tiles.size() * sizeof(TileEntry));
    if (!sites.empty()) std::memcpy(im.sites.mapped, sites.data(), sites.size() * sizeof(SiteEntry));
    im.ctx.flush(im.tiles);
    im.ctx.flush(im.sites);
    im.write_set(st);
    if (host) {
      const VkDeviceSize total =
          gpu::RendererState::tile_plane_offsets(page, static_cast<int>(page.size()), 2, offsets);
      if (Status s = im.ensure(im.readback, total, VK_BUFFER_USAGE_TRANSFER_DST_BIT); !s) return s.error();
    }
    if (compose && !host) {
      if (Status c = im.compose->prepare(observed, page, hyps, photometric, im.params, *compose, st, im.obs_depth,
                                         im.obs_hsv, scene_page.record_all);
          !c)
        return c.error();
    }
    push.n_tiles = static_cast<int32_t>(tiles.size());
    push.n_sites = static_cast<int32_t>(sites.size());

    Status s = im.ctx.submit_and_wait([&](VkCommandBuffer cb) {
      st.record_raster(cb, page, *gms, static_cast<int>(page.size()), stats_, /*score_only=*/true);
      // The render pass's outgoing dependency makes the attachments visible to compute reads.
      vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, im.bind.layout, 0, 1, &im.bind.set, 0, nullptr);
      vkCmdPushConstants(cb, im.bind.layout, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push), &push);
      vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, im.evidence_pipe);
      vkCmdDispatch(cb, static_cast<uint32_t>(tiles.size()), 1, 1);
      if (!sites.empty()) {
        vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, im.sites_pipe);
        vkCmdDispatch(cb, static_cast<uint32_t>((sites.size() + 63) / 64), 1, 1);
      }
      if (host)
        gpu::RendererState::record_tile_copies(cb, page, static_cast<int>(page.size()),
                                               {st.att_depth.image, st.att_hsv.image}, im.readback.buffer, offsets);
      VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
      mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
      mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
      vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                           VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0, nullptr);
      if (compose && !host) im.compose->record(cb);
    });
    if (!s) return s.error();
    if (host) {
      im.ctx.invalidate(im.readback);
      const auto* base = static_cast<const uint8_t*>(im.readback.mapped);
      for (size_t k = 0; k < page.size(); ++k) {
        const gpu::Placement& t = page[k];
        TileRender& tr = host_tiles[t.hyp];
        tr.roi = t.roi;
        tr.level = t.level;
        const size_t n = static_cast<size_t>(t.roi.area());
        auto fit = [&](auto& image) {  // in place: no allocation while the capacity suffices
          image.width = t.roi.width, image.height = t.roi.height;
          image.data.resize(n);
        };
        fit(tr.depth), fit(tr.hsv);
        std::memcpy(tr.depth.data.data(), base + offsets[k], n * 4);
        std::memcpy(tr.hsv.data.data(), base + offsets[k] + n * 4, n * 4);
        // Score mode draws no colour plane: build_cells takes a pixel's colour and its coverage from hsv.
        tr.color = {};
      }
    }
    while (compose && !host) {  // the attachments still hold the page: a too-small record buffer only re-runs the dispatch
      auto done = im.compose->collect(records, near_single);
      if (!done) return done.error();
      if (*done) break;
      ++stats_.compose_reruns;
      if (Status again = im.ctx.submit_and_wait([&](VkCommandBuffer cb) { im.compose->record(cb); }); !again)
        return again.error();
    }
    im.ctx.invalidate(im.counters);
    im.ctx.invalidate(im.site_out);

    const auto* c = static_cast<const uint32_t*>(im.counters.mapped);
    for (size_t k = 0; k < page.size(); ++k) {
      HypothesisEvidence& e = out[page[k].hyp];
      const uint32_t* t = c + k * kCountersPerTile;
      e.rendered_px = t[0];
      e.no_depth_px = t[1];
      e.inlier_px = t[2];
      e.occluded_px = t[3];
      e.conflict_px = t[4];
      e.hue_px = t[5];
      e.gray_px = t[6];
      e.hue_agree_px = t[9];
      e.hue_sum = t[7] / 128.0;
      e.gray_sum = t[8] / 255.0;
      e.score_sum = e.photometric ? e.hue_sum + e.gray_sum : static_cast<double>(e.inlier_px);
    }
    const auto* so = static_cast<const uint32_t*>(im.site_out.mapped);
    for (size_t j = 0; j < site_owner.size(); ++j) {
      const uint32_t* w = so + j * kWordsPerSite;
      SiteEvidence& se = out[site_owner[j].first].sites[site_owner[j].second];
      se.visibility = visibility_from(w[0]);
      if (!se.visible()) continue;
      const int64_t n = w[1], sa = w[2], sb = w[3], saa = w[4], sbb = w[5], sab = w[6];
      const int64_t var_a = n * saa - sa * sa, var_b = n * sbb - sb * sb;
      if (var_a < n * n || var_b < n * n) {
        se.visibility = SiteVisibility::Flat;
        continue;
      }
      se.ncc = static_cast<float>(static_cast<double>(n * sab - sa * sb) /
                                  std::sqrt(static_cast<double>(var_a) * static_cast<double>(var_b)));
    }
  }
  if (host) {
    std::vector<uint8_t> flags;
    if (keep) flags = keep(out);
    auto c = build_cells(observed, host_tiles, hyps, st.library, im.params, *compose, keep ? &flags : nullptr);
    size_t kept = 0;
    for (const TileRender& t : host_tiles) kept += 4 * (t.depth.data.capacity() + t.hsv.data.capacity());
    if (kept > im.readback.size) host_tiles = {};
    if (!c) return c.error();
    *cells = std::move(c).value();
  } else if (compose) {
    std::vector<uint8_t> flags;
    if (keep) flags = keep(out);
    auto c = build_cells_from_records(observed.stride, out, near_single, records.data(), records.size(),
                                      keep ? &flags : nullptr);
    if (!c) return c.error();
    *cells = std::move(c).value();
  }
  return out;
}

}  // namespace hvs
