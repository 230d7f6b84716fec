#version 450
// Per-hypothesis evidence over its tile of the atlas against the observed frame (render/evidence.hpp has
// the definition). One workgroup per tile; integer counters and sums reduced in shared memory, so the
// result does not depend on the order of the additions.
layout(local_size_x = 256) in;

layout(set = 0, binding = 0, r32f) uniform readonly image2D atlas_depth;
layout(set = 0, binding = 1, rgba8) uniform readonly image2D atlas_hsv;
layout(std430, set = 0, binding = 2) readonly buffer ObsDepth { float obs_depth[]; };
layout(std430, set = 0, binding = 3) readonly buffer ObsHsv { uint obs_hsv[]; };  // packed h | s<<8 | i<<16 | valid<<24
struct Tile {
  ivec4 atlas_roi;  // atlas x, y, frame u0, v0
  ivec4 size;       // w, h, photometric, unused
};
layout(std430, set = 0, binding = 4) readonly buffer Tiles { Tile tiles[]; };
// 10 uints per tile: rendered, no_depth, inlier, occluded, conflict, hue_px, gray_px, hue_sum, gray_sum, hue_agree_px
layout(std430, set = 0, binding = 6) buffer Counters { uint counters[]; };

layout(push_constant) uniform Push {
  int frame_w, frame_h;
  float th;           // depth inlier tolerance floor [m]
  uint min_sat8;      // saturation threshold, 8-bit
  int ncc_window;
  float site_depth;
  int n_tiles, n_sites;
  float th_per_m2;  // th(z) = max(th, th_per_m2 z^2) (render/evidence.hpp)
  uint hue_agree8;  // hue_agreement8(hue_agreement_deg): a hue pixel agrees at a distance of at most this
} pc;

// render/evidence.hpp depth_tolerance(): (k z) z, no fused multiply-add, then the floor.
float depth_tolerance(float z) {
  precise float q = (pc.th_per_m2 * z) * z;
  return q > pc.th ? q : pc.th;
}

shared uint s_acc[10];

uvec4 load_hsv8(ivec2 p) { return uvec4(round(imageLoad(atlas_hsv, p) * 255.0)); }

void main() {
  const uint t = gl_WorkGroupID.x;
  if (gl_LocalInvocationIndex < 10) s_acc[gl_LocalInvocationIndex] = 0;
  barrier();
  const Tile T = tiles[t];
  const int w = T.size.x, h = T.size.y;
  const bool photometric = T.size.z != 0;
  uint acc[10] = uint[10](0, 0, 0, 0, 0, 0, 0, 0, 0, 0);
  for (int k = int(gl_LocalInvocationIndex); k < w * h; k += 256) {
    const int x = k % w, y = k / w;
    const ivec2 ap = ivec2(T.atlas_roi.x + x, T.atlas_roi.y + y);
    const uvec4 r = load_hsv8(ap);
    if (r.a == 0u) continue;
    acc[0] += 1u;
    const float dh = imageLoad(atlas_depth, ap).r;
    const int fi = (T.atlas_roi.w + y) * pc.frame_w + (T.atlas_roi.z + x);
    const float dobs = obs_depth[fi];
    if (dobs == 0.0) { acc[1] += 1u; continue; }
    const float diff = dobs - dh;
    if (abs(diff) < depth_tolerance(dh)) {
      acc[2] += 1u;
      if (!photometric) continue;
      const uint o = obs_hsv[fi];
      const uint oh = o & 255u, os = (o >> 8) & 255u, oi = (o >> 16) & 255u;
      if (os >= pc.min_sat8 && r.g >= pc.min_sat8) {
        const int d = abs(int(oh) - int(r.r)), circular = min(d, 256 - d);
        acc[5] += 1u;
        acc[7] += uint(128 - circular);
        if (uint(circular) <= pc.hue_agree8) acc[9] += 1u;
      } else {
        acc[6] += 1u;
        acc[8] += uint(255 - abs(int(oi) - int(r.b)));
      }
    } else if (diff < 0.0) {
      acc[3] += 1u;
    } else {
      acc[4] += 1u;
    }
  }
  for (int i = 0; i < 10; ++i)
    if (acc[i] != 0u) atomicAdd(s_acc[i], acc[i]);
  barrier();
  if (gl_LocalInvocationIndex < 10) counters[t * 10u + gl_LocalInvocationIndex] = s_acc[gl_LocalInvocationIndex];
}
