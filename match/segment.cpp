#include "match/segment.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace hvs::match {

namespace detail {

Status require_positive(const char* what, double v) {
  if (std::isfinite(v) && v > 0) return Status::Ok();
  std::ostringstream os;
  os << what << " must be finite and > 0 (got " << v << ")";
  return Error{os.str()};
}

Status check_depth(const char* what, const DepthImage& depth, const Camera& camera) {
  if (Status s = camera.validate(); !s) return s;
  if (depth.width != camera.width || depth.height != camera.height ||
      depth.data.size() != static_cast<size_t>(camera.width) * camera.height) {
    std::ostringstream os;
    os << what << " image is " << depth.width << "x" << depth.height << " (" << depth.data.size()
       << " pixels) but the camera says " << camera.width << "x" << camera.height;
    return Error{os.str()};
  }
  for (size_t i = 0; i < depth.data.size(); ++i) {
    const float d = depth.data[i];
    if (!std::isfinite(d) || d < 0) {
      std::ostringstream os;
      os << what << " depth at pixel (" << i % depth.width << ", " << i / depth.width << ") is " << d
         << " (must be finite and >= 0; 0 = not measured)";
      return Error{os.str()};
    }
  }
  return Status::Ok();
}

}  // namespace detail

namespace {

// Separable min/max filter with a (2r+1) window; outside pixels are `outside`.
Mask filter(const Mask& in, int r, bool take_max) {
  const int w = in.width, h = in.height;
  Mask tmp(w, h), out(w, h);
  const uint8_t outside = 0;  // erosion: the border clears; dilation: outside adds nothing
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      uint8_t acc = take_max ? 0 : 1;
      for (int k = -r; k <= r; ++k) {
        const int x = u + k;
        const uint8_t p = (x < 0 || x >= w) ? outside : in.at(x, v);
        acc = take_max ? std::max(acc, p) : std::min(acc, p);
      }
      tmp.at(u, v) = acc;
    }
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      uint8_t acc = take_max ? 0 : 1;
      for (int k = -r; k <= r; ++k) {
        const int y = v + k;
        const uint8_t p = (y < 0 || y >= h) ? outside : tmp.at(u, y);
        acc = take_max ? std::max(acc, p) : std::min(acc, p);
      }
      out.at(u, v) = acc;
    }
  return out;
}

}  // namespace

Mask open_mask(const Mask& mask, int radius_px) {
  if (radius_px <= 0 || mask.empty()) return mask;
  Mask bin = mask;
  for (auto& p : bin.data) p = p ? 1 : 0;
  return filter(filter(bin, radius_px, false), radius_px, true);
}

Result<std::vector<Segment>> segments_from_mask(const Mask& mask, const DepthImage& depth, const Camera& camera,
                                                int min_pixels) {
  if (Status s = detail::check_depth("segment", depth, camera); !s) return s.error();
  if (mask.width != depth.width || mask.height != depth.height || mask.data.size() != depth.data.size()) {
    std::ostringstream os;
    os << "segment: mask is " << mask.width << "x" << mask.height << " but the depth image is " << depth.width
       << "x" << depth.height;
    return Error{os.str()};
  }
  if (min_pixels < 1) return Error{"segment: min_pixels must be >= 1 (got " + std::to_string(min_pixels) + ")"};
  const int w = mask.width, h = mask.height;
  std::vector<int> label(mask.data.size(), -1);
  std::vector<Segment> out;
  std::vector<int> stack;
  for (int start = 0; start < w * h; ++start) {
    if (!mask.data[start] || label[start] >= 0) continue;
    Segment seg;
    stack.assign(1, start);
    label[start] = 1;
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      seg.pixels.push_back(i);
      const int u = i % w, v = i / w;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) {
          const int x = u + du, y = v + dv;
          if (x < 0 || y < 0 || x >= w || y >= h) continue;
          const int j = y * w + x;
          if (mask.data[j] && label[j] < 0) {
            label[j] = 1;
            stack.push_back(j);
          }
        }
    }
    if (static_cast<int>(seg.pixels.size()) < min_pixels) continue;
    std::sort(seg.pixels.begin(), seg.pixels.end());
    int u0 = w, v0 = h, u1 = -1, v1 = -1;
    for (int i : seg.pixels) {
      const int u = i % w, v = i / w;
      u0 = std::min(u0, u), v0 = std::min(v0, v), u1 = std::max(u1, u), v1 = std::max(v1, v);
      const float z = depth.data[i];
      if (z > 0) seg.points.push_back(backproject(camera, u, v, z));
    }
    seg.rect = {u0, v0, u1 - u0 + 1, v1 - v0 + 1};
    out.push_back(std::move(seg));
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Segment& a, const Segment& b) { return a.pixels.size() > b.pixels.size(); });
  return out;
}

Result<FramePoints> frame_points(const DepthImage& depth, const Camera& camera, int stride) {
  if (Status s = detail::check_depth("frame", depth, camera); !s) return s.error();
  if (stride < 1) return Error{"frame points: stride must be >= 1 (got " + std::to_string(stride) + ")"};
  FramePoints fp;
  for (int v = 0; v < depth.height; v += stride)
    for (int u = 0; u < depth.width; u += stride) {
      const float z = depth.at(u, v);
      if (z <= 0) continue;
      fp.points.push_back(backproject(camera, u, v, z));
      fp.pixels.push_back(v * depth.width + u);
    }
  return fp;
}

}  // namespace hvs::match
