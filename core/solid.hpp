#pragma once
// A model as a solid, for "objects may touch, never interpenetrate" (verify/collision.hpp): a signed distance
// grid of its surface in the model frame (negative inside), built once per model on first use.
//
// The surface is sampled (area-uniform points on the triangles, or the points of a point set); a grid cell's
// value is its distance to the nearest sample, negative inside. Inside is decided, for a mesh, by the parity of
// the surface crossings along the grid's rows in x, y and z, the majority of the three (a scanline voxelisation:
// right for closed meshes, and a hole in a scanned mesh spoils one direction, not the vote); for a point set, by
// the nearest point's normal, within the points' box (a point set is often one view of an object: its solid is
// what lies behind the seen surface, closed by its oriented box). Values are clamped to +-clamp_m: only the band near the surface matters, and
// deeper cells just count as "deep inside".
#include <Eigen/Core>

#include <atomic>
#include <memory>
#include <mutex>
#include <vector>

#include "core/model.hpp"
#include "core/result.hpp"

namespace hvs {

struct SolidParams {
  double cell_m = 0.003;        ///< grid spacing [m]
  double sample_m = 0.0015;     ///< surface sample spacing [m] (a point set keeps its own points)
  double clamp_m = 0.02;        ///< |distance| is clamped to this [m]
  int max_cells_per_axis = 128; ///< larger models get coarser cells
  size_t max_samples = 200000;  ///< larger surfaces get sparser samples
  Status validate() const;
};

class SolidModel {
 public:
  /// Keeps the model's surface (the grid itself is built by the first query). Errors: an empty model.
  static Result<std::shared_ptr<SolidModel>> create(const Model& model, const SolidParams& params = {});

  /// Signed distance [m] of a model-frame point to the surface (trilinear in the grid; +clamp_m outside it).
  double distance(const Eigen::Vector3d& p) const;

  /// The grid's cells that lie inside the solid (value < 0), as model-frame centres with their depth [m]:
  /// what an interpenetration test walks.
  struct Cell {
    Eigen::Vector3f center;
    float depth;  ///< -distance, > 0
  };
  const std::vector<Cell>& interior() const;
  /// The surface samples thinned to one per grid cell (model frame): what a surface-penetration test walks.
  const std::vector<Eigen::Vector3f>& surface() const;

  double cell_m() const;
  /// The diameter of the largest ball inside the solid [m] (2 x the deepest interior cell; at most 2 x clamp_m):
  /// how thick the model is where it is thickest. A 3.5 mm shell has about 3.5 mm.
  double thickness() const;
  /// Builds the grid now (it is otherwise built by the first query); thread-safe.
  void prepare() const;
  /// Whether the grid is built (by prepare() or a query).
  bool prepared() const { return prepared_.load(std::memory_order_acquire); }

 private:
  SolidModel() = default;
  struct Grid;
  std::vector<uint8_t> inside_votes(const Grid& g) const;  ///< per cell: in how many of x, y, z parity says inside
  SolidParams params_;
  std::vector<Eigen::Vector3f> samples_, normals_;
  std::vector<Eigen::Vector3f> vertices_;  ///< a mesh's, for the inside test (empty for a point set)
  std::vector<uint32_t> triangles_;
  Eigen::Vector3d lo_ = Eigen::Vector3d::Zero(), hi_ = Eigen::Vector3d::Zero();  ///< model box [m]
  OrientedBox obb_;  ///< a point set's solid is closed by it
  mutable std::once_flag once_;
  mutable std::unique_ptr<Grid> grid_;
  mutable std::atomic<bool> prepared_{false};
};

}  // namespace hvs
