#pragma once
// Scene hypotheses (warehouse-picking system, DESIGN.md): a subset X of one frame's object hypotheses is
// scored as a whole, rendered together with mutual occlusion, under physical consistency.
//
// The objective, over the pixels i of the observed grid (render/scene_cells.hpp), with w(i) the member of X
// whose surface is nearest at i (mutual occlusion: the nearest member surface wins) -- in frame pixels (grid
// counts times stride^2):
//
//   Score(X) = P(X) * [ E(X) - w_conflict C(X) - w_clutter L(X) - w_dup D(X) - w_float F(X) ]
//
//   E(X) = sum_i f_D(i) f_C(i) of w(i)    explained: 1 for a depth inlier times the colour term of evidence.hpp
//   C(X) = #{i : w(i) conflicts}          w(i) would hide a surface that is visibly there (observed farther)
//   L(X) = #{i : no member covers i, D_obs(i) > 0, P(i) within clutter_margin_m of a member's box and not on
//          the support plane}
//                                         clutter: observed points near X's objects that X leaves unexplained
//   D(X) = sum_i #{members other than w(i) that are depth inliers at i and do not touch w(i)}
//                                         duplicity: pixels explained twice (near-identical hypotheses). Two
//                                         members of different models touch when the solid test found them
//                                         within the interpenetration tolerance: two objects, physically
//                                         consistent, and the pixels both explain lie along their contact, where
//                                         pose noise lets each surface reach into the other (the YCB-V sugar box
//                                         and potted-meat can share 1.6 kpx of annotation overlap); those are not
//                                         counted twice. Two of the same model always are: a copy of a thin part
//                                         tilted through the original stays within the thin-part tolerance (a
//                                         disc 15 degrees through its own copy), and only D(X) sees it.
//   F(X) = sum over floating members h (lowest point above the support plane by more than max_float_m) not
//          supported by another member of X of h's rendered pixels        (only with a support plane)
//   P(X) = prod over pairs C(h_i, h_j)  (verify/collision.hpp: 0 when the boxes intersect, each shrunk about its
//          centre to half extents min(box_shrink * h, h - box_margin_m), at least 0)
//          * prod over members [not below the support plane by more than max_penetration_m]
//
// P is 0 or 1, so the search maximises the bracket over consistent X (Score(empty) = 0); colliding hypotheses
// are never accepted together. A pixel hidden behind another member costs its hypothesis nothing: only w(i)
// is judged at i, and pixels where something real is in front (Occluded) or the sensor has no depth are
// neutral. Every term is a sum over cells, and cells of hypotheses whose tiles never overlap are disjoint,
// so the score splits exactly into independent groups (connected components of "share a cell", "collide",
// "may support"); each is searched on its own (verify/search.hpp).
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "core/frame.hpp"
#include "core/hypothesis.hpp"
#include "core/plane.hpp"
#include "render/render_model.hpp"
#include "render/scene_cells.hpp"

namespace hvs {

enum class CollisionTest { Solid, ShrunkBox };
const char* collision_test_name(CollisionTest t);  ///< "solid", "shrunk_box"

struct SceneParams {
  ComposeParams compose;          ///< clutter_margin_m: "near a member's box" for L(X) [m]
  double conflict_weight = 1.0;   ///< w_conflict: a conflicting pixel costs as much as an inlier earns
  /// w_clutter. Off by default: without a support plane the table around every object counts as clutter (the
  /// demo: 7,200 px against 27,500 explained); with one (support / estimate_support) its points are excluded.
  double clutter_weight = 0.0;
  double duplicity_weight = 1.0;  ///< w_dup: a pixel explained twice cancels one explanation
  double floating_weight = 0.5;   ///< w_float, per rendered pixel of an unsupported floating member
  /// How two members may not overlap. Solid (the default): the models themselves may touch but not interpenetrate
  /// deeper than max_interpenetration_m, decided for the pairs whose full boxes intersect. ShrunkBox: the seed
  /// system's rule, the boxes shrunk by box_shrink and box_margin_m must not intersect (kept for comparison).
  CollisionTest collision_test = CollisionTest::Solid;
  /// The pose noise of touching objects [m]: deeper interpenetration is a collision. The YCB-Video ground truth
  /// has the sugar box 5 mm into the potted-meat can (6 mm into the pitcher); a duplicate, or an object inside
  /// another, goes far deeper.
  double max_interpenetration_m = 0.008;
  /// ... but never more than this fraction of the thinner model's thickness (SolidModel::thickness(), the
  /// diameter of the largest ball inside it): two copies of a 3.5 mm shell crossing each other share less than
  /// 8 mm, yet half its material inside another object is no touching pose. (0, 1].
  double thin_part_fraction = 0.5;
  double box_shrink = 0.9;        ///< ShrunkBox: collision boxes are shrunk about their centre by this factor
  /// ... and each face moved in by at least this much [m]: the pose noise of touching objects. The YCB-Video
  /// ground truth of frame 2/2 has the sugar box and the potted-meat can 5 mm into each other (6 mm for the
  /// sugar box and the pitcher), more than 10 % of the sugar box's 2.3-cm half thickness.
  double box_margin_m = 0.008;
  /// Support plane (core/plane.hpp: camera frame, normal up, towards the camera): given, or estimated from the frame
  /// when estimate_support is set (estimate_support_plane); no support terms without one.
  std::optional<Plane> support;
  bool estimate_support = false;
  double max_penetration_m = 0.015;  ///< a member whose lowest vertex is further below the plane is infeasible [m]
  double max_float_m = 0.02;         ///< lowest vertex higher than this above the plane: floating [m]
  /// Only hypotheses that pass their individual verdict (verify/verdict.hpp) take part; false: all do.
  bool candidates_must_pass = true;

  Status validate() const;  ///< the message names the field
};

/// The terms of one subset (frame pixels), and whether it is physically consistent.
struct SceneTerms {
  double explained = 0, conflict = 0, clutter = 0, duplicity = 0, floating = 0;
  bool consistent = true;
  double bracket(const SceneParams& p) const {
    return explained - p.conflict_weight * conflict - p.clutter_weight * clutter - p.duplicity_weight * duplicity -
           p.floating_weight * floating;
  }
  double score(const SceneParams& p) const { return consistent ? bracket(p) : 0.0; }
};

struct Collision {
  int a = -1, b = -1;  ///< hypothesis indices, a < b
  /// How deep they interpenetrate [m] (verify/collision.hpp interpenetration(); CollisionTest::Solid), at least
  /// the tolerance (SceneParams::max_interpenetration_m, thin_part_fraction); NaN for the shrunk-box rule, which
  /// measures nothing.
  double depth_m = std::numeric_limits<double>::quiet_NaN();
};

/// Everything the search needs about one frame's hypotheses: cells, collisions, support relations.
struct SceneProblem {
  SceneParams params;
  SceneCells cells;                             ///< restricted to the candidates (others never change a value)
  int hypotheses = 0;
  double pixel_area = 1;                        ///< frame pixels per grid pixel (stride^2)
  std::vector<uint8_t> candidate;               ///< may be a member of X
  std::vector<std::string> excluded_reason;     ///< why a hypothesis is not a candidate ("" for candidates)
  std::vector<Collision> collisions;            ///< between candidates
  std::vector<std::vector<int>> collides;       ///< adjacency of `collisions`
  /// Pairs of candidates of different models whose solids the collision test compared and found within the
  /// tolerance (the Solid test only): two objects that may touch; no duplicity between them. Adjacency lists,
  /// ascending.
  std::vector<std::vector<int>> touching;
  std::optional<Plane> support;          ///< the plane used (given or estimated)
  std::vector<uint8_t> floating;                ///< candidate floats above the plane
  std::vector<std::vector<int>> supporters;     ///< candidates that may carry a floating one
  std::vector<double> floating_cost;            ///< F(X) term of a floating candidate (rendered frame px)
  std::vector<std::vector<int>> groups;         ///< independent groups of candidates (ascending indices)
};

/// Builds the problem: `individually_accepted` per hypothesis (ignored when !candidates_must_pass);
/// `rendered_px` per hypothesis (grid pixels, HypothesisEvidence::rendered_px).
/// How a rejection's detail text names the collision of a with b (called `b_name`) found in `collisions`: "it
/// interpenetrates line 4 by 10.6 mm" (the solid test) or "its box intersects that of line 4" (the shrunk-box rule).
std::string collision_phrase(const std::vector<Collision>& collisions, int a, int b, const std::string& b_name);

Result<SceneProblem> make_scene_problem(SceneCells cells, const std::vector<Hypothesis>& hyps,
                                        const RenderModelLibrary& models,
                                        const std::vector<uint8_t>& individually_accepted,
                                        const std::vector<uint32_t>& rendered_px, const SceneParams& params,
                                        const std::optional<Plane>& support);

/// The terms of subset `in` (in[h] != 0: h is a member) from the cells. Non-candidates must not be members.
SceneTerms evaluate_scene(const SceneProblem& problem, const std::vector<uint8_t>& in);

/// CPU reference of the whole objective straight from the tiles, pixel by pixel, without cells.
SceneTerms compose_reference(const ObservedFrame& observed, const std::vector<TileRender>& tiles,
                             const std::vector<Hypothesis>& hyps, const RenderModelLibrary& models,
                             const EvidenceParams& evidence, const SceneProblem& problem,
                             const std::vector<uint8_t>& in);

/// Dominant plane of the observed points by RANSAC (deterministic under `seed`): inliers within `tolerance_m`,
/// nullopt when fewer than `min_fraction` of the measured points lie on one plane. Normal towards the camera.
std::optional<Plane> estimate_support_plane(const ObservedFrame& observed, double tolerance_m = 0.01,
                                                   double min_fraction = 0.2, int iterations = 300,
                                                   uint64_t seed = 1);

/// The support plane option of `hvs verify --support` and of the service: "none" (nothing), "estimate"
/// (estimate_support = true), or "nx,ny,nz,d" in the camera frame [m], normal up (normalised here).
/// Errors say what was expected and what came.
Status parse_support(const std::string& spec, SceneParams& params);

}  // namespace hvs
