#version 450
// Scene composition (render/scene_cells.hpp): for every pixel of the observed grid, the hypotheses of the
// atlas page whose tiles could show there -- covered (with their per-pixel class and colour value) or "near"
// (an uncovered pixel whose observed point lies in the hypothesis's grown box). Pixels with two or more entries
// are written as compact records (the host orders them by depth and reduces them into cells); pixels with one
// Near entry are counted per tile; single covered pixels are already in the evidence counters. A group of
// overlapping tiles too large for one page is split over pages that record every pixel (min_entries 1); the
// host merges the records of one pixel.
layout(local_size_x = 8, local_size_y = 8) in;

layout(set = 0, binding = 0, r32f) uniform readonly image2D atlas_depth;
layout(set = 0, binding = 1, rgba8) uniform readonly image2D atlas_hsv;
layout(std430, set = 0, binding = 2) readonly buffer ObsDepth { float obs_depth[]; };
layout(std430, set = 0, binding = 3) readonly buffer ObsHsv { uint obs_hsv[]; };  // h | s<<8 | i<<16 | valid<<24
struct Tile {
  ivec4 atlas_roi;  // atlas x, y, frame u0, v0
  ivec4 size;       // w, h, photometric, hypothesis index
  vec4 r0, r1, r2;  // box axes as rows (xyz), box centre component (w), camera frame [m]
  vec4 half_;       // half extents + clutter margin [m]
};
layout(std430, set = 0, binding = 4) readonly buffer Tiles { Tile tiles[]; };
// offsets[0..bins] into the same array, then the tile indices of each bin
layout(std430, set = 0, binding = 5) readonly buffer Bins { uint bins[]; };
layout(std430, set = 0, binding = 6) buffer Records { uint records[]; };
// used words (all requested, even past the capacity), then one single-Near counter per tile
layout(std430, set = 0, binding = 7) buffer Control { uint used; uint near_single[]; };

layout(push_constant) uniform Push {
  int frame_w, frame_h;
  float th;
  uint min_sat8;
  float th_per_m2;
  int bin_size, bins_x;
  uint capacity;  // words in Records
  float cx, cy, inv_fx, inv_fy;
  float plane_x, plane_y, plane_z, plane_w;  // excluded plane (render/scene_cells.hpp on_plane); scalars: no vec4 padding
  float plane_tol;
  int exclude_plane;
  uint min_entries;  // 2: single-entry pixels are in the evidence; 1: every pixel recorded (a group split over pages)
} pc;

float depth_tolerance(float z) {
  precise float q = (pc.th_per_m2 * z) * z;
  return q > pc.th ? q : pc.th;
}

uvec4 load_hsv8(ivec2 p) { return uvec4(round(imageLoad(atlas_hsv, p) * 255.0)); }

// render/scene_cells.cpp near_box_contains(), the same operations in the same order.
bool near_box(Tile T, vec3 p) {
  precise vec3 d = p - vec3(T.r0.w, T.r1.w, T.r2.w);
  precise float q0 = (T.r0.x * d.x + T.r0.y * d.y) + T.r0.z * d.z;
  precise float q1 = (T.r1.x * d.x + T.r1.y * d.y) + T.r1.z * d.z;
  precise float q2 = (T.r2.x * d.x + T.r2.y * d.y) + T.r2.z * d.z;
  return abs(q0) <= T.half_.x && abs(q1) <= T.half_.y && abs(q2) <= T.half_.z;
}

bool on_plane(vec3 p) {
  precise float q = ((pc.plane_x * p.x + pc.plane_y * p.y) + pc.plane_z * p.z) + pc.plane_w;
  return pc.exclude_plane != 0 && abs(q) < pc.plane_tol;
}

// The record entry of an uncovered pixel near the hypothesis at records[w..w+2].
void write_near(uint w, uint hyp) {
  records[w] = hyp | (4u << 24);
  records[w + 1u] = 0u;
  records[w + 2u] = 0u;
}

// The record entry of a covered pixel at records[w..w+2]: hypothesis | state << 24 | kind << 28, the colour
// value, the rendered depth's bits (render/scene_cells.hpp). `o` is the observed packed colour.
void write_covered(uint w, uint hyp, bool photometric, uvec3 r, float dh, float dobs, uint o) {
  const uint oh = o & 255u, os = (o >> 8) & 255u, oi = (o >> 16) & 255u;
  uint state = 0u, kind = 0u, value = 0u;  // NoDepth
  if (dobs != 0.0) {
    const float diff = dobs - dh;
    if (abs(diff) < depth_tolerance(dh)) {
      state = 1u;
      if (photometric) {
        if (os >= pc.min_sat8 && r.g >= pc.min_sat8) {
          const int d = abs(int(oh) - int(r.r));
          kind = 1u;
          value = uint(128 - min(d, 256 - d));
        } else {
          kind = 2u;
          value = uint(255 - abs(int(oi) - int(r.b)));
        }
      }
    } else {
      state = diff < 0.0 ? 2u : 3u;
    }
  }
  records[w] = hyp | (state << 24) | (kind << 28);
  records[w + 1u] = value;
  records[w + 2u] = floatBitsToUint(dh);
}

void main() {
  const ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (p.x >= pc.frame_w || p.y >= pc.frame_h) return;
  const uint bin = uint(p.y / pc.bin_size) * uint(pc.bins_x) + uint(p.x / pc.bin_size);
  const uint b0 = bins[bin], b1 = bins[bin + 1u];
  if (b0 == b1) return;
  const int fi = p.y * pc.frame_w + p.x;
  const float dobs = obs_depth[fi];
  precise float px = (float(p.x) - pc.cx) * pc.inv_fx;
  precise float py = (float(p.y) - pc.cy) * pc.inv_fy;
  precise vec3 P = vec3(px * dobs, py * dobs, dobs);

  // One pass over the bin's tiles finds the entries; the first kLocal are kept (tile, colour, near) so that
  // writing them needs no second look at the atlas. A pixel with more (rare) walks the tiles again.
  const uint kLocal = 16u;
  uint e_tile[kLocal];
  uint e_rgb[kLocal];  // covered: r | g << 8 | b << 16; near: kNearEntry
  const uint kNearEntry = 0xffffffffu;
  uint n = 0u;
  for (uint k = b0; k < b1; ++k) {
    const uint t = bins[k];
    const ivec2 l = p - tiles[t].atlas_roi.zw;
    if (l.x < 0 || l.y < 0 || l.x >= tiles[t].size.x || l.y >= tiles[t].size.y) continue;
    const ivec2 ap = tiles[t].atlas_roi.xy + l;
    const uvec4 r = load_hsv8(ap);
    uint rgb;
    if (r.a != 0u) {
      rgb = r.r | (r.g << 8) | (r.b << 16);
    } else if (dobs > 0.0 && near_box(tiles[t], P) && !on_plane(P)) {
      rgb = kNearEntry;
    } else {
      continue;
    }
    if (n < kLocal) e_tile[n] = t, e_rgb[n] = rgb;
    ++n;
  }
  if (n == 0u) return;
  if (n < pc.min_entries) {  // n == 1 with min_entries 2
    if (e_rgb[0] == kNearEntry) atomicAdd(near_single[e_tile[0]], 1u);
    return;
  }
  const uint need = 2u + 3u * n;
  const uint off = atomicAdd(used, need);
  if (off + need > pc.capacity) return;  // the host sees used > capacity, grows the buffer and runs again
  records[off] = uint(fi);
  records[off + 1u] = n;
  uint w = off + 2u;
  const uint o = obs_hsv[fi];
  if (n <= kLocal) {
    for (uint e = 0u; e < n; ++e) {
      const uint t = e_tile[e];
      const uint hyp = uint(tiles[t].size.w);
      if (e_rgb[e] == kNearEntry) {
        write_near(w, hyp);
        w += 3u;
        continue;
      }
      const uvec3 r = uvec3(e_rgb[e] & 255u, (e_rgb[e] >> 8) & 255u, (e_rgb[e] >> 16) & 255u);
      const float dh = imageLoad(atlas_depth, tiles[t].atlas_roi.xy + (p - tiles[t].atlas_roi.zw)).r;
      write_covered(w, hyp, tiles[t].size.z != 0, r, dh, dobs, o);
      w += 3u;
    }
    return;
  }
  for (uint k = b0; k < b1; ++k) {
    const uint t = bins[k];
    const Tile T = tiles[t];
    const ivec2 l = p - T.atlas_roi.zw;
    if (l.x < 0 || l.y < 0 || l.x >= T.size.x || l.y >= T.size.y) continue;
    const ivec2 ap = T.atlas_roi.xy + l;
    const uvec4 r = load_hsv8(ap);
    const uint hyp = uint(T.size.w);
    if (r.a == 0u) {
      if (dobs > 0.0 && near_box(T, P) && !on_plane(P)) {
        write_near(w, hyp);
        w += 3u;
      }
      continue;
    }
    write_covered(w, hyp, T.size.z != 0, r.rgb, imageLoad(atlas_depth, ap).r, dobs, o);
    w += 3u;
  }
}
