// libFuzzer target: the image path of a frame — the depth decoder (16-bit single channel) and the colour decoder
// (8/16 bit, 1/3/4 channels), both on every input, from memory (decode_depth_image / decode_color_image).
#include <string_view>

#include "core/bop.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const hvs::Result<hvs::DepthImage> d = hvs::decode_depth_image(bytes, 1.0, "input");
  if (d && (d->width <= 0 || d->height <= 0 || d->data.size() != static_cast<size_t>(d->width) * d->height))
    std::abort();
  const hvs::Result<hvs::ColorImage> c = hvs::decode_color_image(bytes, "input");
  if (c && (c->width <= 0 || c->height <= 0 || c->data.size() != static_cast<size_t>(c->width) * c->height))
    std::abort();
  return 0;
}
