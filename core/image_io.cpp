// PNG/JPEG reading and writing through OpenCV (only here: no OpenCV type leaves this file).
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "core/bop.hpp"
#include "core/loader_util.hpp"

namespace hvs {
namespace {

std::string describe(const cv::Mat& m) {
  const int depth = m.depth();
  const char* d = depth == CV_8U    ? "8-bit"
                  : depth == CV_16U ? "16-bit"
                  : depth == CV_32F ? "32-bit float"
                                    : "other-depth";
  std::ostringstream os;
  os << d << " " << m.channels() << "-channel";
  return os.str();
}

/// cv::imread that never throws; errors name the path.
Result<cv::Mat> imread_checked(const std::string& path, int flags) {
  if (!detail::file_exists(path)) return Error{path + ": image file does not exist"};
  cv::Mat m;
  try {
    m = cv::imread(path, flags);
  } catch (const std::exception& e) {
    return Error{path + ": cannot decode the image (" + e.what() + ")"};
  }
  if (m.empty()) return Error{path + ": cannot decode the image (unsupported or corrupt file)"};
  if (m.cols > Camera::kMaxSide || m.rows > Camera::kMaxSide) {
    std::ostringstream os;
    os << path << ": image is " << m.cols << "x" << m.rows << ", larger than " << Camera::kMaxSide << " px per side";
    return Error{os.str()};
  }
  return m;
}

Status imwrite_checked(const std::string& path, const cv::Mat& m) {
  try {
    if (!cv::imwrite(path, m)) return Error{path + ": cannot write the image"};
  } catch (const std::exception& e) {
    return Error{path + ": cannot write the image (" + e.what() + ")"};
  }
  return Status::Ok();
}

}  // namespace

Result<DepthImage> read_depth_png(const std::string& path, double depth_scale) {
  if (!std::isfinite(depth_scale) || depth_scale <= 0)
    return Error{path + ": depth_scale must be finite and > 0 (got " + std::to_string(depth_scale) + ")"};
  // IMREAD_UNCHANGED keeps the stored depth and channel count (the default flags give 8UC3).
  Result<cv::Mat> m = imread_checked(path, cv::IMREAD_UNCHANGED | cv::IMREAD_ANYDEPTH);
  if (!m) return m.error();
  if (m->type() != CV_16UC1)
    return Error{path + ": depth image must be a 16-bit single-channel PNG, but it is " + describe(*m)};
  DepthImage out(m->cols, m->rows, 0.f);
  const double to_m = depth_scale / 1000.0;
  for (int v = 0; v < m->rows; ++v) {
    const uint16_t* row = m->ptr<uint16_t>(v);
    for (int u = 0; u < m->cols; ++u) out.at(u, v) = static_cast<float>(row[u] * to_m);
  }
  return out;
}

Result<ColorImage> read_color_image(const std::string& path) {
  Result<cv::Mat> m = imread_checked(path, cv::IMREAD_UNCHANGED);
  if (!m) return m.error();
  cv::Mat img = *m;
  if (img.depth() == CV_16U) img.convertTo(img, CV_8U, 1.0 / 257.0);
  if (img.depth() != CV_8U)
    return Error{path + ": colour image must be 8 or 16 bits per channel, but it is " + describe(img)};
  cv::Mat rgb;
  try {
    switch (img.channels()) {
      case 1: cv::cvtColor(img, rgb, cv::COLOR_GRAY2RGB); break;
      case 3: cv::cvtColor(img, rgb, cv::COLOR_BGR2RGB); break;
      case 4: cv::cvtColor(img, rgb, cv::COLOR_BGRA2RGB); break;
      default: return Error{path + ": colour image has " + std::to_string(img.channels()) + " channels"};
    }
  } catch (const std::exception& e) {
    return Error{path + ": cannot convert the image to RGB (" + e.what() + ")"};
  }
  ColorImage out(rgb.cols, rgb.rows);
  for (int v = 0; v < rgb.rows; ++v) {
    const cv::Vec3b* row = rgb.ptr<cv::Vec3b>(v);
    for (int u = 0; u < rgb.cols; ++u) out.at(u, v) = Rgb8{row[u][0], row[u][1], row[u][2]};
  }
  return out;
}

Status write_depth_png(const std::string& path, const DepthImage& depth, double depth_scale) {
  if (!std::isfinite(depth_scale) || depth_scale <= 0)
    return Error{path + ": depth_scale must be finite and > 0 (got " + std::to_string(depth_scale) + ")"};
  if (depth.width <= 0 || depth.height <= 0 || depth.data.size() != static_cast<size_t>(depth.width) * depth.height)
    return Error{path + ": depth image is empty or its size does not match its pixel data"};
  cv::Mat m(depth.height, depth.width, CV_16UC1);
  const double to_raw = 1000.0 / depth_scale;
  for (int v = 0; v < depth.height; ++v) {
    uint16_t* row = m.ptr<uint16_t>(v);
    for (int u = 0; u < depth.width; ++u) {
      const double d = depth.at(u, v);
      const double raw = std::round(d * to_raw);
      if (!std::isfinite(d) || d < 0 || raw > 65535) {
        std::ostringstream os;
        os << path << ": depth " << d << " m at pixel (" << u << ", " << v
           << ") cannot be stored as 16-bit with depth_scale " << depth_scale;
        return Error{os.str()};
      }
      row[u] = static_cast<uint16_t>(raw);
    }
  }
  return imwrite_checked(path, m);
}

Status write_color_png(const std::string& path, const ColorImage& color) {
  if (color.width <= 0 || color.height <= 0 || color.data.size() != static_cast<size_t>(color.width) * color.height)
    return Error{path + ": colour image is empty or its size does not match its pixel data"};
  cv::Mat m(color.height, color.width, CV_8UC3);
  for (int v = 0; v < color.height; ++v) {
    cv::Vec3b* row = m.ptr<cv::Vec3b>(v);
    for (int u = 0; u < color.width; ++u) {
      const Rgb8 c = color.at(u, v);
      row[u] = cv::Vec3b(c.b, c.g, c.r);
    }
  }
  return imwrite_checked(path, m);
}

namespace detail {

Result<Image<Rgba8>> read_rgba_image(const std::string& path) {
  Result<cv::Mat> m = imread_checked(path, cv::IMREAD_UNCHANGED);
  if (!m) return m.error();
  cv::Mat img = *m;
  if (img.depth() == CV_16U) img.convertTo(img, CV_8U, 1.0 / 257.0);
  if (img.depth() != CV_8U)
    return Error{path + ": texture must be 8 or 16 bits per channel, but it is " + describe(img)};
  cv::Mat rgba;
  try {
    switch (img.channels()) {
      case 1: cv::cvtColor(img, rgba, cv::COLOR_GRAY2RGBA); break;
      case 3: cv::cvtColor(img, rgba, cv::COLOR_BGR2RGBA); break;
      case 4: cv::cvtColor(img, rgba, cv::COLOR_BGRA2RGBA); break;
      default: return Error{path + ": texture has " + std::to_string(img.channels()) + " channels"};
    }
  } catch (const std::exception& e) {
    return Error{path + ": cannot convert the texture to RGBA (" + e.what() + ")"};
  }
  Image<Rgba8> out(rgba.cols, rgba.rows);
  for (int v = 0; v < rgba.rows; ++v) {
    const cv::Vec4b* row = rgba.ptr<cv::Vec4b>(v);
    for (int u = 0; u < rgba.cols; ++u) out.at(u, v) = Rgba8{row[u][0], row[u][1], row[u][2], row[u][3]};
  }
  return out;
}

}  // namespace detail
}  // namespace hvs
