#include "verify/verdict.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

namespace hvs {
namespace {

template <typename... Args>
std::string fmt(const char* format, Args... args) {
  char buf[160];
  std::snprintf(buf, sizeof buf, format, args...);
  return buf;
}

bool in_unit(double x) { return x >= 0 && x <= 1; }

}  // namespace

Status VerifyParams::validate() const {
  if (Status s = evidence.validate(); !s) {
    std::string m = s.message();  // "EvidenceParams: field ..." -> "VerifyParams: evidence.field ..."
    const std::string prefix = "EvidenceParams: ";
    if (m.rfind(prefix, 0) == 0) m = m.substr(prefix.size());
    return Error{"VerifyParams: evidence." + m};
  }
  auto bad = [](const std::string& what) { return Status(Error{"VerifyParams: " + what}); };
  if (pixel_stride < 1 || pixel_stride > kMaxPixelStride)
    return bad("pixel_stride must be in [1, " + std::to_string(kMaxPixelStride) + "] (got " +
               std::to_string(pixel_stride) + ")");
  if (!in_unit(min_visible_fraction))
    return bad("min_visible_fraction must be in [0, 1] (got " + std::to_string(min_visible_fraction) + ")");
  if (!in_unit(min_inlier_fraction))
    return bad("min_inlier_fraction must be in [0, 1] (got " + std::to_string(min_inlier_fraction) + ")");
  if (!in_unit(max_conflict_fraction))
    return bad("max_conflict_fraction must be in [0, 1] (got " + std::to_string(max_conflict_fraction) + ")");
  if (!in_unit(min_hue_consistency))
    return bad("min_hue_consistency must be in [0, 1] (got " + std::to_string(min_hue_consistency) + ")");
  // The agreement threshold, this multiple of the chance agreement, is a fraction: at most 1.
  const double max_over_chance = 1.0 / hue_chance_agreement(evidence.hue_agreement_deg);
  if (!(min_hue_agreement_over_chance >= 0 && min_hue_agreement_over_chance <= max_over_chance))
    return bad("min_hue_agreement_over_chance must be in [0, " + std::to_string(max_over_chance) + "] (got " +
               std::to_string(min_hue_agreement_over_chance) + ")");
  if (!(min_site_ncc >= -1 && min_site_ncc <= 1))
    return bad("min_site_ncc must be in [-1, 1] (got " + std::to_string(min_site_ncc) + ")");
  if (Status s = cascade.validate(); !s) return bad("cascade." + s.message().substr(s.message().find(": ") + 2));
  return {};
}

Status CascadeParams::validate() const {
  auto bad = [](const std::string& what) { return Status(Error{"CascadeParams: " + what}); };
  if (first_samples < 16 || first_samples > (1u << 24))
    return bad("first_samples must be in [16, 16777216] (got " + std::to_string(first_samples) + ")");
  if (!(z >= 0 && z <= 100)) return bad("z must be in [0, 100] (got " + std::to_string(z) + ")");
  if (min_samples < 1) return bad("min_samples must be >= 1 (got " + std::to_string(min_samples) + ")");
  return {};
}

const char* coarse_backend_name(CoarseBackend b) {
  switch (b) {
    case CoarseBackend::Auto: return "auto";
    case CoarseBackend::Device: return "device";
    case CoarseBackend::Cpu: return "cpu";
  }
  return "?";
}

std::optional<CoarseBackend> parse_coarse_backend(const std::string& name) {
  for (CoarseBackend b : {CoarseBackend::Auto, CoarseBackend::Device, CoarseBackend::Cpu})
    if (name == coarse_backend_name(b)) return b;
  return std::nullopt;
}

const char* reason_name(RejectReason r) {
  switch (r) {
    case RejectReason::None: return "accepted";
    case RejectReason::NotVisible: return "not_visible";
    case RejectReason::TooFewInliers: return "too_few_inliers";
    case RejectReason::TooManyConflicts: return "too_many_conflicts";
    case RejectReason::HueMismatch: return "hue_mismatch";
    case RejectReason::SiteBelowThreshold: return "site_below_threshold";
    case RejectReason::BelowSupport: return "below_support";
    case RejectReason::Collision: return "collision";
    case RejectReason::NotInBestScene: return "not_in_best_scene";
  }
  return "unknown";
}

Verdict judge(const HypothesisEvidence& e, const VerifyParams& p) {
  Verdict v;
  const uint32_t measured = e.measured_px(), visible = e.visible_px();
  if (visible > 0) v.inlier_fraction = static_cast<double>(e.inlier_px) / visible;
  if (measured > 0) {
    v.conflict_fraction = static_cast<double>(e.conflict_px) / measured;
    v.score = std::clamp(e.score_sum / measured, 0.0, 1.0);
  }
  if (e.photometric && e.hue_px >= p.min_hue_px && e.hue_px > 0) {
    v.hue_consistency = e.hue_sum / e.hue_px;
    v.hue_agreement = static_cast<double>(e.hue_agree_px) / e.hue_px;
  }
  for (const SiteEvidence& s : e.sites) {
    if (!s.visible()) continue;
    ++v.sites_visible;
    v.min_site_ncc = std::min(v.min_site_ncc, static_cast<double>(s.ncc));
  }
  auto reject = [&](RejectReason r, std::string detail) {
    v.accepted = false;
    v.reason = r;
    v.detail = std::move(detail);
    return v;
  };

  // 1. Enough of the hypothesis must be seen with depth to say anything about it.
  const double measured_fraction = e.rendered_px ? static_cast<double>(measured) / e.rendered_px : 0.0;
  if (measured < p.min_visible_px || measured_fraction < p.min_visible_fraction) {
    v.score = 0;
    return reject(RejectReason::NotVisible,
                  fmt("measured %u of %u rendered px (%.3f); need >= %u px and >= %.3f", measured, e.rendered_px,
                      measured_fraction, p.min_visible_px, p.min_visible_fraction));
  }
  // 2. Source-score f_D, negative side: the hypothesis would hide surfaces that are visibly there.
  if (v.conflict_fraction > p.max_conflict_fraction)
    return reject(RejectReason::TooManyConflicts,
                  fmt("conflicts %.3f > %.3f", v.conflict_fraction, p.max_conflict_fraction));
  // 3. Source-score f_D: the share of the unhidden area that the depth confirms (holes count against it).
  if (v.inlier_fraction < p.min_inlier_fraction)
    return reject(RejectReason::TooFewInliers, fmt("inliers %.3f < %.3f", v.inlier_fraction, p.min_inlier_fraction));
  // 4. Source-score f_C: mean hue agreement where both sides are saturated enough to have a hue, and hues that
  //    agree more often than unrelated colours would (a near but wrong hue passes the mean, not this).
  if (v.hue_consistency >= 0 && v.hue_consistency < p.min_hue_consistency)
    return reject(RejectReason::HueMismatch,
                  fmt("hue consistency %.3f < %.3f", v.hue_consistency, p.min_hue_consistency));
  const double chance = hue_chance_agreement(p.evidence.hue_agreement_deg);
  if (v.hue_agreement >= 0 && v.hue_agreement < p.min_hue_agreement_over_chance * chance)
    return reject(RejectReason::HueMismatch,
                  fmt("hue agreement %.3f < %.3f (%.2f x %.3f, unrelated colours within %.1f deg)", v.hue_agreement,
                      p.min_hue_agreement_over_chance * chance, p.min_hue_agreement_over_chance, chance,
                      hue_agreement8(p.evidence.hue_agreement_deg) * 360.0 / 256.0));
  // 5. Correlation sites: every visible site must correlate highly.
  if (v.sites_visible > 0 && v.min_site_ncc < p.min_site_ncc)
    return reject(RejectReason::SiteBelowThreshold, fmt("site ncc %.3f < %.3f", v.min_site_ncc, p.min_site_ncc));

  v.accepted = true;
  v.reason = RejectReason::None;
  v.detail = fmt("inliers %.3f, conflicts %.3f", v.inlier_fraction, v.conflict_fraction);
  if (v.hue_consistency >= 0) v.detail += fmt(", hue %.3f (agreement %.3f)", v.hue_consistency, v.hue_agreement);
  if (v.sites_visible > 0) v.detail += fmt(", min site ncc %.3f over %d sites", v.min_site_ncc, v.sites_visible);
  return v;
}

}  // namespace hvs
