#version 450
// Linear depth [m], shaded albedo (headlight Lambert, two-sided) and the instance id.
layout(location = 0) in vec3 v_pcam;
layout(location = 1) in vec3 v_ncam;
layout(location = 2) in vec2 v_uv;
layout(location = 3) in vec2 v_disc;
layout(location = 4) in vec4 v_color;
layout(location = 5) flat in ivec2 v_misc;

layout(set = 1, binding = 0) uniform sampler2D albedo_tex;
layout(push_constant) uniform Push { vec2 atlas_size; float ambient; float pad; } pc;

#ifdef SCORE_ONLY
// Scoring variant (render pass with two colour attachments): only what the evidence shaders read.
layout(location = 0) out float o_depth;
layout(location = 1) out vec4 o_hsv;
#else
layout(location = 0) out float o_depth;
layout(location = 1) out vec4 o_color;
layout(location = 2) out int o_id;
layout(location = 3) out vec4 o_hsv;  // hue, saturation, intensity (render/hsv.hpp), covered
#endif

// render/hsv.hpp, in float, quantised by the UNORM8 attachment (hue rounded mod 256 by hand).
vec4 hsv8(vec3 c) {
  float mx = max(c.r, max(c.g, c.b)), mn = min(c.r, min(c.g, c.b)), d = mx - mn;
  float h = 0.0;
  if (d > 0.0) {
    if (mx == c.r) h = mod((c.g - c.b) / d + 6.0, 6.0);
    else if (mx == c.g) h = (c.b - c.r) / d + 2.0;
    else h = (c.r - c.g) / d + 4.0;
    h /= 6.0;
  }
  float s = mx > 0.0 ? d / mx : 0.0;
  float i = 0.299 * c.r + 0.587 * c.g + 0.114 * c.b;
  float h8 = float(int(floor(h * 256.0 + 0.5)) & 255);
  return vec4(h8 / 255.0, clamp(s, 0.0, 1.0), clamp(i, 0.0, 1.0), 1.0);
}

void main() {
  if (dot(v_disc, v_disc) > 1.0) discard;  // point-set quads cut to discs
  vec3 albedo = v_color.rgb;
  if ((v_misc.y & 1) != 0) albedo *= texture(albedo_tex, v_uv).rgb;
  vec3 n = normalize(v_ncam);
  vec3 view = -normalize(v_pcam);
  float shade = pc.ambient + (1.0 - pc.ambient) * abs(dot(n, view));
  o_depth = v_pcam.z;
  vec3 shaded = clamp(albedo * shade, 0.0, 1.0);
  o_hsv = hsv8(shaded);
#ifndef SCORE_ONLY
  o_color = vec4(shaded, 1.0);
  o_id = v_misc.x;
#endif
}
