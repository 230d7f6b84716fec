#pragma once
// One observed RGB-D frame: depth in metres, colour RGB8, and the camera that took both.
#include "core/camera.hpp"
#include "core/image.hpp"

namespace hvs {

struct Frame {
  Camera camera;
  DepthImage depth;  ///< float32 metres, 0 = not measured; camera.width x camera.height
  ColorImage color;  ///< RGB8, same size as depth; may be empty for range-only frames

  /// Checks the camera and that depth (and colour, when present) match its size; depth finite and >= 0.
  Status validate() const;
};

}  // namespace hvs
