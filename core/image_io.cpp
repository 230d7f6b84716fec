// PNG/JPEG reading and writing through OpenCV (only here: no OpenCV type leaves this file).
#include <cmath>
#include <cstring>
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

/// Width and height from an image file's header, without decoding it.
struct HeaderSize {
  uint64_t width = 0, height = 0;
};

uint32_t be32(const unsigned char* p) { return uint32_t{p[0]} << 24 | uint32_t{p[1]} << 16 | uint32_t{p[2]} << 8 | p[3]; }
uint16_t be16(const unsigned char* p) { return static_cast<uint16_t>(p[0] << 8 | p[1]); }

/// PNG: the IHDR chunk must come first (PNG spec 5.6). JPEG: the first SOFn marker segment. TIFF: the first IFD's
/// ImageWidth (256) and ImageLength (257). Anything else is refused: OpenCV's other decoders are not exposed.
Result<HeaderSize> header_size(std::string_view b, const std::string& what) {
  const auto* p = reinterpret_cast<const unsigned char*>(b.data());
  const size_t n = b.size();
  auto bad = [&](const char* format) { return Error{what + ": cannot decode the image (corrupt " + std::string(format) + " header)"}; };
  if (n >= 8 && std::memcmp(p, "\x89PNG\r\n\x1a\n", 8) == 0) {
    if (n < 24 || std::memcmp(p + 12, "IHDR", 4) != 0) return bad("PNG");
    return HeaderSize{be32(p + 16), be32(p + 20)};
  }
  if (n >= 3 && p[0] == 0xFF && p[1] == 0xD8 && p[2] == 0xFF) {
    size_t i = 2;
    while (i + 4 <= n) {
      if (p[i] != 0xFF) return bad("JPEG");
      const unsigned m = p[i + 1];
      if (m == 0xFF) {  // fill byte
        ++i;
        continue;
      }
      if (m == 0xD8 || m == 0x01 || (m >= 0xD0 && m <= 0xD7)) {  // markers without a length
        i += 2;
        continue;
      }
      if (m == 0xD9 || m == 0xDA) break;  // end of image / start of scan before any frame header
      const size_t len = be16(p + i + 2);
      if (len < 2) return bad("JPEG");
      const bool sof = m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
      if (sof) {
        if (len < 7 || i + 9 > n) return bad("JPEG");
        return HeaderSize{be16(p + i + 7), be16(p + i + 5)};
      }
      i += 2 + len;
    }
    return bad("JPEG");
  }
  const bool le = n >= 4 && std::memcmp(p, "II*\0", 4) == 0, be = n >= 4 && std::memcmp(p, "MM\0*", 4) == 0;
  if (le || be) {
    auto u16 = [&](size_t o) -> uint32_t { return le ? (p[o] | p[o + 1] << 8) : be16(p + o); };
    auto u32 = [&](size_t o) -> uint32_t {
      return le ? (uint32_t{p[o]} | uint32_t{p[o + 1]} << 8 | uint32_t{p[o + 2]} << 16 | uint32_t{p[o + 3]} << 24)
                : be32(p + o);
    };
    if (n < 8) return bad("TIFF");
    const uint64_t ifd = u32(4);
    if (ifd + 2 > n) return bad("TIFF");
    const uint32_t entries = u16(ifd);
    HeaderSize s;
    for (uint32_t e = 0; e < entries; ++e) {
      const uint64_t o = ifd + 2 + uint64_t{12} * e;
      if (o + 12 > n) return bad("TIFF");
      const uint32_t tag = u16(o), type = u16(o + 2);
      const uint32_t v = type == 3 ? u16(o + 8) : u32(o + 8);  // SHORT or LONG
      if (tag == 256) s.width = v;
      if (tag == 257) s.height = v;
    }
    if (s.width == 0 || s.height == 0) return bad("TIFF");
    return s;
  }
  return Error{what + ": cannot decode the image (not a PNG, JPEG or TIFF file)"};
}

/// cv::imdecode that never throws, after the header's size has been checked against the limits.
Result<cv::Mat> decode_checked(std::string_view bytes, int flags, const std::string& what, const ImageLimits& lim) {
  if (bytes.size() > lim.max_file_bytes)
    return Error{what + ": image file is " + std::to_string(bytes.size()) + " bytes, more than the limit of " +
                 std::to_string(lim.max_file_bytes) + " (ImageLimits::max_file_bytes)"};
  Result<HeaderSize> hs = header_size(bytes, what);
  if (!hs) return hs.error();
  if (hs->width > static_cast<uint64_t>(lim.max_side) || hs->height > static_cast<uint64_t>(lim.max_side) ||
      hs->width * hs->height > lim.max_pixels) {
    std::ostringstream os;
    os << what << ": image is " << hs->width << "x" << hs->height << ", larger than " << lim.max_side
       << " px per side or " << lim.max_pixels << " px in all (ImageLimits::max_side, max_pixels)";
    return Error{os.str()};
  }
  cv::Mat m;
  try {
    const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
    m = cv::imdecode(raw, flags);
  } catch (const std::exception& e) {
    return Error{what + ": cannot decode the image (" + e.what() + ")"};
  }
  if (m.empty()) return Error{what + ": cannot decode the image (unsupported or corrupt file)"};
  if (m.cols > lim.max_side || m.rows > lim.max_side) {  // a decoder that disagrees with the header
    std::ostringstream os;
    os << what << ": image is " << m.cols << "x" << m.rows << ", larger than " << lim.max_side << " px per side";
    return Error{os.str()};
  }
  return m;
}

/// The file's bytes (bounded), then decode_checked; errors name the path.
Result<cv::Mat> imread_checked(const std::string& path, int flags, const ImageLimits& lim = {}) {
  if (!detail::file_exists(path)) return Error{path + ": image file does not exist"};
  Result<std::string> bytes = detail::read_file_bytes(path, lim.max_file_bytes);
  if (!bytes) return bytes.error();
  return decode_checked(*bytes, flags, path, lim);
}

Status imwrite_checked(const std::string& path, const cv::Mat& m) {
  try {
    if (!cv::imwrite(path, m)) return Error{path + ": cannot write the image"};
  } catch (const std::exception& e) {
    return Error{path + ": cannot write the image (" + e.what() + ")"};
  }
  return Status::Ok();
}

Result<DepthImage> to_depth(Result<cv::Mat> m, double depth_scale, const std::string& what) {
  if (!m) return m.error();
  if (m->type() != CV_16UC1)
    return Error{what + ": depth image must be a 16-bit single-channel PNG, but it is " + describe(*m)};
  DepthImage out(m->cols, m->rows, 0.f);
  const double to_m = depth_scale / 1000.0;
  for (int v = 0; v < m->rows; ++v) {
    const uint16_t* row = m->ptr<uint16_t>(v);
    for (int u = 0; u < m->cols; ++u) out.at(u, v) = static_cast<float>(row[u] * to_m);
  }
  return out;
}

Status check_depth_scale(double depth_scale, const std::string& what) {
  if (!std::isfinite(depth_scale) || depth_scale <= 0)
    return Error{what + ": depth_scale must be finite and > 0 (got " + std::to_string(depth_scale) + ")"};
  return Status::Ok();
}

// IMREAD_UNCHANGED keeps the stored depth and channel count (the default flags give 8UC3).
constexpr int kDepthFlags = cv::IMREAD_UNCHANGED | cv::IMREAD_ANYDEPTH;

Result<ColorImage> to_color(Result<cv::Mat> m, const std::string& what) {
  if (!m) return m.error();
  cv::Mat img = *m;
  if (img.depth() == CV_16U) img.convertTo(img, CV_8U, 1.0 / 257.0);
  if (img.depth() != CV_8U)
    return Error{what + ": colour image must be 8 or 16 bits per channel, but it is " + describe(img)};
  cv::Mat rgb;
  try {
    switch (img.channels()) {
      case 1: cv::cvtColor(img, rgb, cv::COLOR_GRAY2RGB); break;
      case 3: cv::cvtColor(img, rgb, cv::COLOR_BGR2RGB); break;
      case 4: cv::cvtColor(img, rgb, cv::COLOR_BGRA2RGB); break;
      default: return Error{what + ": colour image has " + std::to_string(img.channels()) + " channels"};
    }
  } catch (const std::exception& e) {
    return Error{what + ": cannot convert the image to RGB (" + e.what() + ")"};
  }
  ColorImage out(rgb.cols, rgb.rows);
  for (int v = 0; v < rgb.rows; ++v) {
    const cv::Vec3b* row = rgb.ptr<cv::Vec3b>(v);
    for (int u = 0; u < rgb.cols; ++u) out.at(u, v) = Rgb8{row[u][0], row[u][1], row[u][2]};
  }
  return out;
}

}  // namespace

Result<DepthImage> read_depth_png(const std::string& path, double depth_scale, const ImageLimits& limits) {
  if (Status s = check_depth_scale(depth_scale, path); !s) return s.error();
  return to_depth(imread_checked(path, kDepthFlags, limits), depth_scale, path);
}

Result<DepthImage> decode_depth_image(std::string_view bytes, double depth_scale, const std::string& what,
                                      const ImageLimits& limits) {
  if (Status s = check_depth_scale(depth_scale, what); !s) return s.error();
  return to_depth(decode_checked(bytes, kDepthFlags, what, limits), depth_scale, what);
}

Result<ColorImage> read_color_image(const std::string& path, const ImageLimits& limits) {
  return to_color(imread_checked(path, cv::IMREAD_UNCHANGED, limits), path);
}

Result<ColorImage> decode_color_image(std::string_view bytes, const std::string& what, const ImageLimits& limits) {
  return to_color(decode_checked(bytes, cv::IMREAD_UNCHANGED, what, limits), what);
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

Result<std::string> encode_color_png(const ColorImage& color) {
  if (color.width <= 0 || color.height <= 0 || color.data.size() != static_cast<size_t>(color.width) * color.height)
    return Error{"colour image is empty or its size does not match its pixel data", ErrorCode::InvalidArgument};
  cv::Mat m(color.height, color.width, CV_8UC3);
  for (int v = 0; v < color.height; ++v) {
    cv::Vec3b* row = m.ptr<cv::Vec3b>(v);
    for (int u = 0; u < color.width; ++u) {
      const Rgb8 c = color.at(u, v);
      row[u] = cv::Vec3b(c.b, c.g, c.r);
    }
  }
  std::vector<uchar> out;
  try {
    if (!cv::imencode(".png", m, out)) return Error{"the image cannot be encoded as PNG"};
  } catch (const std::exception& e) {
    return Error{std::string("the image cannot be encoded as PNG (") + e.what() + ")"};
  }
  return std::string(out.begin(), out.end());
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
  if (!detail::file_exists(path)) return Error{path + ": image file does not exist"};
  Result<std::string> bytes = detail::read_file_bytes(path, ImageLimits{}.max_file_bytes);
  if (!bytes) return bytes.error();
  return decode_rgba_image(*bytes, path);
}

Result<Image<Rgba8>> decode_rgba_image(const std::string& bytes, const std::string& path) {
  Result<cv::Mat> m = decode_checked(bytes, cv::IMREAD_UNCHANGED, path, ImageLimits{});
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
