#pragma once
// Closed triangle meshes from 2D profiles, for the demo assets: prisms (a polygon extruded along y) and solids of
// revolution about y. Faces are counter-clockwise seen from outside; vertices are duplicated along hard edges
// (flat normals), shared normals only where a profile vertex is marked smooth.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

namespace hvs::tools {

struct Mesh {
  std::vector<Eigen::Vector3f> positions;  ///< [m]
  std::vector<Eigen::Vector3f> normals;    ///< unit
  std::vector<Eigen::Vector2f> uvs;        ///< one per position (zero unless set by the caller)
  std::vector<uint32_t> indices;           ///< triangles

  /// Adds a triangle of existing vertices, wound so that its geometric normal agrees with `outward`.
  void add_triangle(uint32_t a, uint32_t b, uint32_t c, const Eigen::Vector3d& outward);
  uint32_t add_vertex(const Eigen::Vector3d& p, const Eigen::Vector3d& n, const Eigen::Vector2d& uv = {0, 0});
  void append(const Mesh& other);
  void translate(const Eigen::Vector3d& d);
};

/// Ear-clipping triangulation of a simple polygon (either orientation); triangles index into `poly`.
std::vector<std::array<int, 3>> triangulate_polygon(const std::vector<Eigen::Vector2d>& poly);

/// Prism: the simple polygon `profile` given as (x, z) points, extruded over y in [y0, y1]. Side faces get flat
/// normals, except at profile vertices with smooth[i] = true, where the two adjacent sides share one normal.
Mesh extrude_xz(const std::vector<Eigen::Vector2d>& profile, double y0, double y1,
                const std::vector<bool>& smooth = {});

/// Solid of revolution: the closed polygon `profile` of (r, y) points (r > 0) turned about the y axis in
/// `segments` steps. Each profile edge becomes one band; bands[i] receives the triangles of edge i -> i+1.
/// Returns one mesh per distinct band id in `band_of_edge` (ids 0..k-1), e.g. to colour parts differently.
std::vector<Mesh> revolve_y(const std::vector<Eigen::Vector2d>& profile, int segments,
                            const std::vector<int>& band_of_edge);

/// Faces of the axis-aligned box with half extents h centred at the origin, in the order +x, -x, +y, -y, +z, -z;
/// 4 vertices each, uv = ((a + 1) / 2, (1 - b) / 2) for the face's in-plane coordinates a, b in [-1, 1] (on the
/// +z face a = x / h.x and b = y / h.y: seen from above with x right, image row 0 lies at +y).
std::array<Mesh, 6> box_faces(const Eigen::Vector3d& h);

}  // namespace hvs::tools
