#include "render/observed.hpp"

#include "render/hsv.hpp"

namespace hvs {

Result<ObservedFrame> prepare_observed(const Frame& frame) {
  if (Status s = frame.validate(); !s) return s.error();
  ObservedFrame out;
  out.camera = frame.camera;
  out.depth = frame.depth;
  out.hsv = Image<Rgba8>(frame.camera.width, frame.camera.height, Rgba8{});
  out.has_color = !frame.color.empty();
  if (out.has_color)
    for (size_t i = 0; i < frame.color.data.size(); ++i) out.hsv.data[i] = hsv8(frame.color.data[i]);
  return out;
}

}  // namespace hvs
