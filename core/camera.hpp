#pragma once
// OpenCV pinhole camera: x right, y down, z forward; pixel (0,0) is the centre of the top-left pixel.
#include "core/result.hpp"

namespace hvs {

struct Camera {
  double fx = 0;   ///< focal length x [px]
  double fy = 0;   ///< focal length y [px]
  double cx = 0;   ///< principal point x [px], pixel centres at integers
  double cy = 0;   ///< principal point y [px]
  int width = 0;   ///< image width [px]
  int height = 0;  ///< image height [px]

  /// Largest accepted image side [px]; bounds every allocation that follows from a camera.
  static constexpr int kMaxSide = 16384;

  /// Checks finiteness, positive focal lengths and a size in (0, kMaxSide].
  Status validate() const;
  /// Builds and validates a camera.
  static Result<Camera> create(double fx, double fy, double cx, double cy, int width, int height);

  /// Camera of the crop starting at pixel (u0, v0) with size w x h (DESIGN.md: cx - u0, cy - v0).
  Camera crop(int u0, int v0, int w, int h) const { return {fx, fy, cx - u0, cy - v0, w, h}; }
};

}  // namespace hvs
