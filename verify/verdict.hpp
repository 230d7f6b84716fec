#pragma once
// The verdict on one hypothesis from its evidence: accepted or rejected with the reason, and its
// verification score. All thresholds live in VerifyParams (defaults chosen on the LM-O and YCB-Video
// samples of ../shared/data; the same in every test).
#include <optional>
#include <string>

#include "render/evidence.hpp"

namespace hvs {

/// The coarse-to-fine cascade of verify/cascade.hpp: each hypothesis is scored first on a bounded number of tile
/// samples and rejected there only when a depth fraction is beyond its threshold by the sampling margin; the others are
/// scored on four times as many samples, and so on up to every pixel (VerifyParams::pixel_stride).
/// Which backend scores the cascade's coarse levels (EvidenceBackend::coarse_backend).
enum class CoarseBackend {
  Auto,    ///< the CPU reference where the backend runs on a software Vulkan device (lavapipe), else the backend
  Device,  ///< the backend itself, every level
  Cpu,     ///< the CPU reference (render/cpu_renderer.hpp), whatever the backend
};
const char* coarse_backend_name(CoarseBackend b);  ///< "auto", "device", "cpu"
/// The backend named by coarse_backend_name(); nullopt for any other name.
std::optional<CoarseBackend> parse_coarse_backend(const std::string& name);

struct CascadeParams {
  bool enabled = true;             ///< off: every hypothesis is scored at full resolution
  uint32_t first_samples = 1024;   ///< tile samples (ROI area / stride^2) at most at the first level
  /// Margin of a coarse rejection in standard errors of the sampled fraction at the threshold (cascade.hpp).
  /// 4: a binomial estimate lies beyond it with probability 3e-5.
  double z = 4.0;
  /// A fraction over fewer samples than this never rejects coarsely (its standard error is not small).
  uint32_t min_samples = 64;
  /// Auto: on lavapipe the coarse levels go to the CPU reference. Their tiles are small, and lavapipe's cost per
  /// tile is a floor (about 42 us at stride 8 against 18 us for the CPU reference, bench/README.md). Both compute
  /// the same evidence (tests compare them), so the choice changes the time, not the verdicts.
  CoarseBackend coarse_backend = CoarseBackend::Auto;

  Status validate() const;  ///< the message names the field
};

// Defaults chosen once on the real samples of ../shared/data with the CPU backend (tests/verify/test_verify_real:
// LM-O scene 2 image 3, the can at 0.97 m, Kinect v1; YCB-V test 1/1 and 2/2, 7 objects at 0.54-0.86 m, Xtion)
// and the label box (tests/verify/test_sites). Fractions at the GT vs. the perturbed poses the tests reject
// (turns of 20 / 30 degrees about the camera and model axes, shifts of 2 / 3 cm, moves toward the camera):
//   conflict fraction   GT: LM-O 0.169 (Kinect v1 does not see the thin handle), YCB-V 0.004-0.027
//                       perturbed: >= 0.198 (sugar box moved 3 cm along its face), typically 0.3-1.0
//   inlier fraction     GT: 0.82 (mug, 13 % depth holes; LM-O 0.82) ... 0.96
//   hue consistency     GT: 0.65 (master chef can: frame 2's camera colours are shifted ~30 degrees) ... 0.94
//   hue agreement       GT: 0.20 (the same can) ... 0.82 of the hue pixels within 14 degrees, against 0.082 for
//                       unrelated colours; a uniformly red model on an orange surface: 0 (its mean f_C is 0.83)
//   site NCC (label box, synthetic) true pose >= 0.86, label turned by 180 degrees: min -0.41 (hand-placed
//                       sites) / -0.39 (select_sites)
// Blind spots on these data: turns about the symmetry axis of round bodies (can, mug, pitcher).
struct VerifyParams {
  EvidenceParams evidence;            ///< per-pixel tolerances (depth th(z), saturation, NCC window), evidence.hpp
  uint32_t min_visible_px = 150;      ///< fewer measured visible pixels -> NotVisible [px]
  double min_visible_fraction = 0.05; ///< measured / rendered below this -> NotVisible
  /// inlier_px / visible_px (rendered, not hidden: inliers, conflicts and depth holes) below this -> TooFewInliers.
  /// GT >= 0.82; 0.75 leaves room for objects with more depth holes.
  double min_inlier_fraction = 0.75;
  /// conflict_px / measured_px above this -> TooManyConflicts. Between LM-O's GT (0.169) and the closest wrong
  /// pose (0.198): the one threshold that separates both data sets, with the depth tolerance of evidence.hpp.
  double max_conflict_fraction = 0.18;
  uint32_t min_hue_px = 100;          ///< hue is judged only with at least this many hue pixels
  /// mean f_C over hue pixels below this -> HueMismatch. GT >= 0.65; unrelated colours give ~0.5.
  double min_hue_consistency = 0.6;
  /// Agreement (hue_agree_px / hue_px, render/evidence.hpp) below this multiple of the agreement of unrelated
  /// colours (hue_chance_agreement) -> HueMismatch. The mean f_C alone cannot tell near hues apart: red against
  /// orange, 30 degrees, gives f_C = 0.83, less of an error than the master chef can's own 27-45 degree colour
  /// offset on YCB-V frame 2. Agreement can: the right model's pixels agree far more often than by chance even with
  /// such an offset (0.20), a near but wrong hue agrees nowhere. 1: colours must agree at least as often as
  /// unrelated colours would. 0 turns the rule off (the mean alone).
  double min_hue_agreement_over_chance = 1.0;
  /// any visible site below this -> SiteBelowThreshold. Label box: true pose >= 0.86, turned label min <= -0.39.
  double min_site_ncc = 0.5;
  /// Score every s-th pixel in u and v (render/observed.hpp): s^2 fewer pixels to render and compare. Pixel
  /// counts (min_visible_px, min_hue_px) stay in frame pixels; fractions are unchanged; NCC windows keep their footprint
  /// (ncc_window_samples in render/evidence.hpp). 1 = every pixel (bench/README.md has the speed of 2 and 3).
  int pixel_stride = 1;
  CascadeParams cascade;              ///< coarse-to-fine scoring with the same verdicts (verify/cascade.hpp)

  /// Checks ranges; the message names the field.
  Status validate() const;
};

enum class RejectReason {
  None = 0,           ///< accepted
  NotVisible,         ///< too little of the hypothesis can be seen with depth
  TooFewInliers,      ///< too little of the unhidden area is confirmed by the depth (it disagrees or is missing)
  TooManyConflicts,   ///< the hypothesis would hide surfaces that are visibly there
  HueMismatch,        ///< colour disagrees
  SiteBelowThreshold, ///< a correlation site correlates poorly
  // Scene search (verify/scene.hpp), for hypotheses that pass on their own:
  BelowSupport,       ///< it would sink into the support plane
  Collision,          ///< its box intersects that of a hypothesis of the best scene
  NotInBestScene,     ///< the best scene is better without it (a duplicate, or explained by the others)
};

const char* reason_name(RejectReason r);  ///< "accepted", "not_visible", "too_few_inliers", ...

struct Verdict {
  bool accepted = false;
  RejectReason reason = RejectReason::None;
  std::string detail;          ///< the numbers behind the decision, e.g. "inliers 0.31 < 0.50"
  double score = 0;            ///< verification score in [0, 1]: score_sum / measured_px, 0 when rejected as not visible
  double inlier_fraction = 0;  ///< inlier_px / visible_px (depth holes count against it)
  double conflict_fraction = 0;  ///< conflict_px / measured_px
  double hue_consistency = -1; ///< mean f_C over hue pixels; -1 when not judged
  double hue_agreement = -1;   ///< hue_agree_px / hue_px; -1 when not judged (as hue_consistency)
  double min_site_ncc = 2;     ///< lowest NCC of the visible sites; 2 when none visible
  int sites_visible = 0;
};

/// Checks in order: NotVisible, TooManyConflicts, TooFewInliers, HueMismatch, SiteBelowThreshold.
Verdict judge(const HypothesisEvidence& evidence, const VerifyParams& params);

}  // namespace hvs
