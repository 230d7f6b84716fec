#include "core/camera.hpp"

#include <cmath>
#include <sstream>

namespace hvs {

Status Camera::validate() const {
  auto bad = [](const char* what, double v) {
    std::ostringstream os;
    os << "camera: " << what << " must be finite and > 0 (got " << v << ")";
    return Status(Error{os.str()});
  };
  if (!std::isfinite(fx) || fx <= 0) return bad("fx", fx);
  if (!std::isfinite(fy) || fy <= 0) return bad("fy", fy);
  if (!std::isfinite(cx) || !std::isfinite(cy)) {
    std::ostringstream os;
    os << "camera: principal point (" << cx << ", " << cy << ") is not finite";
    return Error{os.str()};
  }
  if (width <= 0 || height <= 0 || width > kMaxSide || height > kMaxSide) {
    std::ostringstream os;
    os << "camera: image size " << width << "x" << height << " is outside 1.." << kMaxSide << " px per side";
    return Error{os.str()};
  }
  return Status::Ok();
}

Result<Camera> Camera::create(double fx_, double fy_, double cx_, double cy_, int width_, int height_) {
  Camera c{fx_, fy_, cx_, cy_, width_, height_};
  if (Status s = c.validate(); !s) return s.error();
  return c;
}

}  // namespace hvs
