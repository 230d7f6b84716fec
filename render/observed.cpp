#include "render/observed.hpp"

#include "render/hsv.hpp"

namespace hvs {

Result<ObservedFrame> prepare_observed(const Frame& frame, int stride, const DepthHoleRules& holes) {
  if (Status s = frame.validate(); !s) return s.error();
  if (stride < 1 || stride > kMaxPixelStride)
    return Error{"pixel stride must be in [1, " + std::to_string(kMaxPixelStride) + "], got " + std::to_string(stride)};
  auto explained = explained_holes(frame.depth, frame.camera, holes);
  if (!explained) return explained.error();
  auto depth_at = [&](int u, int v) { return explained->at(u, v) ? kExplainedHoleDepth : frame.depth.at(u, v); };
  ObservedFrame out;
  out.stride = stride;
  out.has_color = !frame.color.empty();
  const Camera& c = frame.camera;
  if (stride == 1) {
    out.camera = c;
    out.depth = frame.depth;
    for (size_t i = 0; i < out.depth.data.size(); ++i)
      if (explained->data[i]) out.depth.data[i] = kExplainedHoleDepth;
    out.hsv = Image<Rgba8>(c.width, c.height, Rgba8{});
    if (out.has_color)
      for (size_t i = 0; i < frame.color.data.size(); ++i) out.hsv.data[i] = hsv8(frame.color.data[i]);
    return out;
  }
  const double s = stride;
  out.camera = {c.fx / s, c.fy / s, c.cx / s, c.cy / s, (c.width + stride - 1) / stride,
                (c.height + stride - 1) / stride};
  out.depth = DepthImage(out.camera.width, out.camera.height);
  out.hsv = Image<Rgba8>(out.camera.width, out.camera.height, Rgba8{});
  for (int v = 0; v < out.camera.height; ++v)
    for (int u = 0; u < out.camera.width; ++u) {
      out.depth.at(u, v) = depth_at(u * stride, v * stride);
      if (out.has_color) out.hsv.at(u, v) = hsv8(frame.color.at(u * stride, v * stride));
    }
  return out;
}

Result<const ObservedFrame*> ObservedGrids::get(const Frame& frame, int stride, const DepthHoleRules& holes) {
  if (frame_ && frame_ != &frame) return Error{"observed grids: these grids belong to another frame"};
  auto it = grids_.find(stride);
  if (it == grids_.end()) {
    auto obs = prepare_observed(frame, stride, holes);
    if (!obs) return obs.error();
    frame_ = &frame;
    it = grids_.emplace(stride, std::move(obs).value()).first;
  }
  return &it->second;
}

}  // namespace hvs
