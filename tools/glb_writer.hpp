#pragma once
// The demo-asset generators use the glb writer of core/ (core/glb_writer.hpp).
#include "core/glb_writer.hpp"

namespace hvs::tools {
using hvs::encode_glb;
using hvs::GlbAsset;
using hvs::GlbMaterial;
using hvs::GlbPrimitive;
using hvs::srgb_to_linear;
using hvs::write_glb;
}  // namespace hvs::tools
