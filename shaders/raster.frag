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

layout(location = 0) out float o_depth;
layout(location = 1) out vec4 o_color;
layout(location = 2) out int o_id;

void main() {
  if (dot(v_disc, v_disc) > 1.0) discard;  // point-set quads cut to discs
  vec3 albedo = v_color.rgb;
  if ((v_misc.y & 1) != 0) albedo *= texture(albedo_tex, v_uv).rgb;
  vec3 n = normalize(v_ncam);
  vec3 view = -normalize(v_pcam);
  float shade = pc.ambient + (1.0 - pc.ambient) * abs(dot(n, view));
  o_depth = v_pcam.z;
  o_color = vec4(clamp(albedo * shade, 0.0, 1.0), 1.0);
  o_id = v_misc.x;
}
