#include "render/cpu_renderer.hpp"

#include <algorithm>
#include <string>

#include "core/parallel.hpp"
#include "render/cpu_raster.hpp"

namespace hvs {
namespace {

/// A validated hypothesis: its model and the level of detail to draw.
struct Job {
  const RenderModel* model = nullptr;
  int level = 0;
  Pose pose;
};

/// Checks params, camera and every hypothesis once; errors name the hypothesis index.
Result<std::vector<Job>> prepare(const RenderModelLibrary& models, const RenderParams& params, const Camera& camera,
                                 const std::vector<Hypothesis>& hyps) {
  if (Status s = params.validate(); !s) return s.error();
  if (Status s = camera.validate(); !s) return s.error();
  std::vector<Job> jobs;
  jobs.reserve(hyps.size());
  for (size_t i = 0; i < hyps.size(); ++i) {
    const Hypothesis& h = hyps[i];
    const RenderModel* m = models.find(h.model_id);
    if (!m) return Error{"hypothesis " + std::to_string(i) + ": unknown model id " + std::to_string(h.model_id)};
    if (m->levels.empty()) return Error{"hypothesis " + std::to_string(i) + ": model " + std::to_string(h.model_id) +
                                        " has no levels"};
    if (Status s = h.T_cam_model.validate(params.rotation_tolerance); !s)
      return Error{"hypothesis " + std::to_string(i) + ": " + s.message()};
    const int level = params.use_lod ? select_level(*m, camera, h.T_cam_model, params.max_error_px) : 0;
    jobs.push_back({m, level, h.T_cam_model});
  }
  return jobs;
}

raster::RasterParams raster_params(const RenderParams& p) { return {p.near_m, p.far_m, p.ambient}; }

}  // namespace

CpuRenderer::CpuRenderer(const RenderModelLibrary& models, const RenderParams& params)
    : models_(models), params_(params) {}

Result<std::vector<TileRender>> CpuRenderer::render_tiles(const Camera& camera, const std::vector<Hypothesis>& hyps) {
  auto jobs = prepare(models_, params_, camera, hyps);
  if (!jobs) return jobs.error();
  std::vector<TileRender> tiles(hyps.size());
  parallel_for(hyps.size(), [&](size_t i) {
    const Job& job = (*jobs)[i];
    TileRender& tile = tiles[i];
    tile.hypothesis = static_cast<int>(i);
    tile.level = job.level;
    const std::optional<Rect> roi = hypothesis_roi(camera, *job.model, job.pose, params_);
    if (!roi) return;
    tile.roi = *roi;
    tile.depth = DepthImage(roi->width, roi->height, 0.0f);
    tile.color = Image<Rgba8>(roi->width, roi->height, Rgba8{});
    tile.hsv = Image<Rgba8>(roi->width, roi->height, Rgba8{});
    raster::Target target{roi->u0, roi->v0, &tile.depth, &tile.color};
    target.hsv = &tile.hsv;
    raster::draw(raster::make_draw_item(*job.model, job.level, job.pose), camera, raster_params(params_), target);
  });
  return tiles;
}

Result<FullFrameRender> CpuRenderer::render_full(const Camera& camera, const std::vector<Hypothesis>& hyps) {
  auto jobs = prepare(models_, params_, camera, hyps);
  if (!jobs) return jobs.error();
  std::vector<raster::DrawItem> items(hyps.size());
  parallel_for(hyps.size(), [&](size_t i) {
    const Job& job = (*jobs)[i];
    items[i] = raster::make_draw_item(*job.model, job.level, job.pose, static_cast<int32_t>(i) + 1);
  });

  FullFrameRender out;
  out.depth = DepthImage(camera.width, camera.height, 0.0f);
  out.color = Image<Rgba8>(camera.width, camera.height, Rgba8{});
  out.instance = Image<int32_t>(camera.width, camera.height, 0);
  // One band of rows per core: every band draws all hypotheses in request order, so each pixel sees the same
  // sequence of fragments as in a single-threaded pass.
  const int bands = std::clamp(static_cast<int>(worker_count()), 1, camera.height);
  const int band_rows = (camera.height + bands - 1) / bands;
  parallel_for(static_cast<size_t>(bands), [&](size_t b) {
    const int row_begin = static_cast<int>(b) * band_rows;
    raster::Target target{0, 0, &out.depth, &out.color, &out.instance, row_begin, row_begin + band_rows};
    for (const raster::DrawItem& item : items) raster::draw(item, camera, raster_params(params_), target);
  });
  return out;
}

}  // namespace hvs
