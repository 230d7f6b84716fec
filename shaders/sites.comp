#version 450
// Correlation sites (render/evidence.hpp): visibility tests and the integer box sums of the NCC window,
// one invocation per site.
layout(local_size_x = 64) in;

layout(set = 0, binding = 0, r32f) uniform readonly image2D atlas_depth;
layout(set = 0, binding = 1, rgba8) uniform readonly image2D atlas_hsv;
layout(std430, set = 0, binding = 2) readonly buffer ObsDepth { float obs_depth[]; };
layout(std430, set = 0, binding = 3) readonly buffer ObsHsv { uint obs_hsv[]; };
struct Tile {
  ivec4 atlas_roi;
  ivec4 size;
};
layout(std430, set = 0, binding = 4) readonly buffer Tiles { Tile tiles[]; };
struct Site {
  ivec4 uv_tile;  // u, v (window centre in the frame), tile index, in_front
  vec4 z;         // site depth [m]
};
layout(std430, set = 0, binding = 5) readonly buffer Sites { Site sites[]; };
// 8 uints per site: visibility, n, Sa, Sb, Saa, Sbb, Sab, pad
layout(std430, set = 0, binding = 7) buffer SiteOut { uint site_out[]; };

layout(push_constant) uniform Push {
  int frame_w, frame_h;
  float th;
  uint min_sat8;
  int ncc_window;
  float site_depth;
  int n_tiles, n_sites;
  float th_per_m2;  // th(z) = max(th, th_per_m2 z^2) (render/evidence.hpp)
} pc;

// render/evidence.hpp depth_tolerance(): (k z) z, no fused multiply-add, then the floor.
float depth_tolerance(float z) {
  precise float q = (pc.th_per_m2 * z) * z;
  return q > pc.th ? q : pc.th;
}

const uint kVisible = 0u, kOutside = 1u, kSelfOccluded = 2u, kOccluded = 3u, kNoDepth = 4u;

// Rendered intensity (0 outside the silhouette or the tile) and depth at a frame pixel.
bool rendered(Tile T, ivec2 f, out uint intensity, out float depth) {
  intensity = 0u;
  depth = 0.0;
  const ivec2 q = f - T.atlas_roi.zw;
  if (q.x < 0 || q.y < 0 || q.x >= T.size.x || q.y >= T.size.y) return false;
  const ivec2 ap = T.atlas_roi.xy + q;
  const uvec4 r = uvec4(round(imageLoad(atlas_hsv, ap) * 255.0));
  if (r.a == 0u) return false;
  intensity = r.b;
  depth = imageLoad(atlas_depth, ap).r;
  return true;
}

void main() {
  const uint s = gl_GlobalInvocationID.x;
  if (s >= uint(pc.n_sites)) return;
  const Site S = sites[s];
  const int u = S.uv_tile.x, v = S.uv_tile.y;
  const Tile T = tiles[S.uv_tile.z];
  const float z = S.z.x;
  uint vis = kVisible;
  uint n = 0u, sa = 0u, sb = 0u, saa = 0u, sbb = 0u, sab = 0u;
  if (S.uv_tile.w == 0 || u < 0 || v < 0 || u >= pc.frame_w || v >= pc.frame_h) {
    vis = kOutside;
  } else {
    bool seen = false;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        uint i;
        float d;
        if (rendered(T, ivec2(u + dx, v + dy), i, d) && abs(d - z) < pc.site_depth) seen = true;
      }
    const float dobs = obs_depth[v * pc.frame_w + u];
    if (!seen) vis = kSelfOccluded;
    else if (dobs == 0.0) vis = kNoDepth;
    else if (dobs < z - depth_tolerance(z)) vis = kOccluded;
  }
  if (vis == kVisible) {
    const int r = pc.ncc_window / 2;
    for (int y = max(0, v - r); y <= min(pc.frame_h - 1, v + r); ++y)
      for (int x = max(0, u - r); x <= min(pc.frame_w - 1, u + r); ++x) {
        uint a;
        float d;
        rendered(T, ivec2(x, y), a, d);
        const uint b = (obs_hsv[y * pc.frame_w + x] >> 16) & 255u;
        n += 1u;
        sa += a;
        sb += b;
        saa += a * a;
        sbb += b * b;
        sab += a * b;
      }
  }
  site_out[s * 8u + 0u] = vis;
  site_out[s * 8u + 1u] = n;
  site_out[s * 8u + 2u] = sa;
  site_out[s * 8u + 3u] = sb;
  site_out[s * 8u + 4u] = saa;
  site_out[s * 8u + 5u] = sbb;
  site_out[s * 8u + 6u] = sab;
  site_out[s * 8u + 7u] = 0u;
}
