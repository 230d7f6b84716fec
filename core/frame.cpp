#include "core/frame.hpp"

#include <cmath>
#include <sstream>

namespace hvs {

Status Frame::validate() const {
  if (Status s = camera.validate(); !s) return s;
  auto size_error = [&](const char* what, int w, int h) {
    std::ostringstream os;
    os << what << " image is " << w << "x" << h << " but the camera says " << camera.width << "x" << camera.height;
    return Status(Error{os.str()});
  };
  if (depth.width != camera.width || depth.height != camera.height)
    return size_error("depth", depth.width, depth.height);
  if (depth.data.size() != static_cast<size_t>(depth.width) * depth.height) {
    std::ostringstream os;
    os << "depth image holds " << depth.data.size() << " pixels but is declared " << depth.width << "x" << depth.height;
    return Error{os.str()};
  }
  if (!color.empty() || color.width != 0 || color.height != 0) {
    if (color.width != camera.width || color.height != camera.height)
      return size_error("colour", color.width, color.height);
    if (color.data.size() != static_cast<size_t>(color.width) * color.height) {
      std::ostringstream os;
      os << "colour image holds " << color.data.size() << " pixels but is declared " << color.width << "x"
         << color.height;
      return Error{os.str()};
    }
  }
  for (size_t i = 0; i < depth.data.size(); ++i) {
    const float d = depth.data[i];
    if (!std::isfinite(d) || d < 0) {
      std::ostringstream os;
      os << "depth at pixel (" << i % depth.width << ", " << i / depth.width << ") is " << d
         << " (must be finite and >= 0; 0 = not measured)";
      return Error{os.str()};
    }
  }
  return Status::Ok();
}

}  // namespace hvs
