#version 450
// Projects a model into its region-of-interest tile of the atlas (DESIGN.md "Conventions"):
// clip coordinates of the tile from K (cx - u0, cy - v0, tile W x H), gl_ClipDistance keeps the
// triangle inside the tile, then a linear map moves the tile to its place in the atlas.
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(location = 0) in vec3 in_pos;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec2 in_uv;
layout(location = 3) in vec2 in_disc;
layout(location = 4) in vec4 in_color;

layout(std430, set = 0, binding = 0) readonly buffer Instances { Instance inst[]; };
layout(push_constant) uniform Push { vec2 atlas_size; float ambient; float pad; } pc;

layout(location = 0) out vec3 v_pcam;
layout(location = 1) out vec3 v_ncam;
layout(location = 2) out vec2 v_uv;
layout(location = 3) out vec2 v_disc;
layout(location = 4) out vec4 v_color;
layout(location = 5) flat out ivec2 v_misc;

out gl_PerVertex {
  vec4 gl_Position;
  float gl_ClipDistance[4];
};

void main() {
  Instance I = inst[gl_InstanceIndex];
  vec4 p = I.model_view * vec4(in_pos, 1.0);
  float W = I.roi.z, H = I.roi.w;
  float cx = I.intrinsics.z - I.roi.x, cy = I.intrinsics.w - I.roi.y;
  float n = I.atlas.z, f = I.atlas.w;
  float w = p.z;
  float xt = (2.0 * I.intrinsics.x / W) * p.x + ((2.0 * cx + 1.0) / W - 1.0) * p.z;
  float yt = (2.0 * I.intrinsics.y / H) * p.y + ((2.0 * cy + 1.0) / H - 1.0) * p.z;
  gl_ClipDistance[0] = w + xt;
  gl_ClipDistance[1] = w - xt;
  gl_ClipDistance[2] = w + yt;
  gl_ClipDistance[3] = w - yt;
  vec2 A = pc.atlas_size;
  float xa = xt * (W / A.x) + w * ((W + 2.0 * I.atlas.x) / A.x - 1.0);
  float ya = yt * (H / A.y) + w * ((H + 2.0 * I.atlas.y) / A.y - 1.0);
  gl_Position = vec4(xa, ya, f * (p.z - n) / (f - n), w);

  v_pcam = p.xyz;
  v_ncam = mat3(I.model_view) * in_normal;
  v_uv = in_uv;
  v_disc = in_disc;
  v_color = in_color;
  v_misc = I.misc.xy;
}
