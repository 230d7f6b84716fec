#include "match/ppf.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "core/kdtree.hpp"
#include "core/normals.hpp"
#include "core/parallel.hpp"

namespace hvs::match {

struct PpfModel::Impl {
  std::vector<Eigen::Vector3f> points, normals;
  /// The model pairs grouped by feature key, one word each: model reference point << kAlphaBits | alpha bin + 1
  /// (the angle of the pair's second point about the reference frame's x axis, in angle_step bins over [-pi, pi]).
  /// Four bytes a pair keep the voting's reads in cache (the pairs of one key are read for every scene pair).
  static constexpr uint32_t kAlphaBits = 10;
  std::vector<uint32_t> table;
  std::vector<uint32_t> offsets;  // table entries of key k: [offsets[k], offsets[k + 1]); keys past the end: none
  double distance_step = 0, angle_step = 0;
  int angle_bins = 0;
};

namespace {

constexpr double kPi = 3.14159265358979323846;

double angle(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  return std::acos(std::clamp(static_cast<double>(a.dot(b)), -1.0, 1.0));
}

// Equation (1): F(m1, m2) = (|d|, angle(n1, d), angle(n2, d), angle(n1, n2)), discretised into one key.
bool feature_key(const Eigen::Vector3f& p1, const Eigen::Vector3f& n1, const Eigen::Vector3f& p2,
                 const Eigen::Vector3f& n2, const PpfModel::Impl& m, uint32_t& key) {
  const Eigen::Vector3f d = p2 - p1;
  const float len = d.norm();
  if (len <= 0) return false;
  const Eigen::Vector3f u = d / len;
  const auto q = [&](double a) { return static_cast<uint32_t>(std::min<double>(a / m.angle_step, m.angle_bins - 1)); };
  const uint32_t fd = static_cast<uint32_t>(len / m.distance_step);
  const uint32_t na = static_cast<uint32_t>(m.angle_bins);
  key = ((fd * na + q(angle(n1, u))) * na + q(angle(n2, u))) * na + q(angle(n1, n2));
  return true;
}

// An angle in [-pi, pi] as its bin of `step` radians counted from -pi.
int32_t alpha_bin(double a, double step) { return static_cast<int32_t>(std::floor((a + kPi) / step)); }

// The local frame of a reference point (section 3.3): p to the origin, n onto +x.
struct RefFrame {
  Eigen::Matrix3f R;
  Eigen::Vector3f p;
  RefFrame(const Eigen::Vector3f& p_, const Eigen::Vector3f& n) : R(Eigen::Quaternionf::FromTwoVectors(n, Eigen::Vector3f::UnitX())), p(p_) {}
  float alpha(const Eigen::Vector3f& q) const {
    const Eigen::Vector3f t = R * (q - p);
    return std::atan2(t.z(), t.y());
  }
};

Pose pose_from(const RefFrame& s, const RefFrame& m, double alpha) {
  // Equation (2): s_i = T_s^-1 Rx(alpha) T_m m_i, with alpha = alpha_s - alpha_m in our sign convention.
  const Eigen::Matrix3d R = s.R.cast<double>().transpose() * Eigen::AngleAxisd(alpha, Eigen::Vector3d::UnitX()).toRotationMatrix() *
                            m.R.cast<double>();
  return {R, s.p.cast<double>() - R * m.p.cast<double>()};
}

}  // namespace

Status PpfParams::validate() const {
  for (auto [what, v] : {std::pair{"ppf: model_voxel_fraction", model_voxel_fraction},
                         {"ppf: scene_voxel_fraction", scene_voxel_fraction},
                         {"ppf: angle_step_rad", angle_step_rad},
                         {"ppf: distance_step_fraction", distance_step_fraction},
                         {"ppf: position_cluster_fraction", position_cluster_fraction},
                         {"ppf: rotation_cluster_rad", rotation_cluster_rad}})
    if (Status s = detail::require_positive(what, v); !s) return s;
  if (angle_step_rad > kPi) return Error{"ppf: angle_step_rad must be <= pi"};
  if (distance_step_fraction < 0.005) return Error{"ppf: distance_step_fraction must be >= 0.005"};
  if (angle_step_rad < 0.01) return Error{"ppf: angle_step_rad must be >= 0.01 (at most 629 angle bins)"};
  if (scene_reference_sampling < 1) return Error{"ppf: scene_reference_sampling must be >= 1"};
  if (normal_neighbours < 3) return Error{"ppf: normal_neighbours must be >= 3"};
  if (max_candidates < 1) return Error{"ppf: max_candidates must be >= 1"};
  return Status::Ok();
}

Result<PpfModel> PpfModel::create(const Model& model, const PpfParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  if (model.normals.size() != model.positions.size() || !(model.diameter > 0))
    return Error{"ppf: model " + std::to_string(model.id) + " needs one normal per vertex and a diameter"};
  auto impl = std::make_shared<Impl>();
  for (int i : voxel_subsample(model.positions, p.model_voxel_fraction * model.diameter))
    impl->points.push_back(model.positions[i]), impl->normals.push_back(model.normals[i].normalized());
  if (impl->points.size() < 10) return Error{"ppf: the model sample has fewer than 10 points"};
  if (impl->points.size() > 20000) return Error{"ppf: the model sample has more than 20000 points; raise model_voxel_fraction"};
  impl->distance_step = p.distance_step_fraction * model.diameter;
  impl->angle_step = p.angle_step_rad;
  impl->angle_bins = static_cast<int>(std::ceil(kPi / p.angle_step_rad)) + 1;
  // Section 3.2: the global model description, every ordered pair of sampled points, grouped by key with a
  // counting sort (keys are dense: distance bin x three angle bins), so a plain offset array finds a key's pairs.
  const size_t n = impl->points.size();
  struct Pair {
    uint32_t key, word;
  };
  std::vector<Pair> pairs;
  pairs.reserve(n * (n - 1));
  uint32_t max_key = 0;
  for (size_t i = 0; i < n; ++i) {
    const RefFrame f(impl->points[i], impl->normals[i]);
    for (size_t j = 0; j < n; ++j) {
      uint32_t key;
      if (i == j || !feature_key(impl->points[i], impl->normals[i], impl->points[j], impl->normals[j], *impl, key)) continue;
      // + 1: a float alpha a hair below -pi bins to -1.
      const uint32_t bin = static_cast<uint32_t>(alpha_bin(f.alpha(impl->points[j]), p.angle_step_rad) + 1);
      pairs.push_back({key, static_cast<uint32_t>(i) << Impl::kAlphaBits | bin});
      max_key = std::max(max_key, key);
    }
  }
  impl->offsets.assign(pairs.empty() ? 1 : max_key + 2, 0);
  for (const Pair& q : pairs) ++impl->offsets[q.key + 1];
  for (size_t k = 1; k < impl->offsets.size(); ++k) impl->offsets[k] += impl->offsets[k - 1];
  impl->table.resize(pairs.size());
  std::vector<uint32_t> next(impl->offsets.begin(), impl->offsets.end() - 1);
  for (const Pair& q : pairs) impl->table[next[q.key]++] = q.word;
  PpfModel m;
  m.model_id_ = model.id, m.diameter_ = model.diameter, m.params_ = p;
  m.impl_ = std::move(impl);
  return m;
}

Result<std::vector<Candidate>> ppf_candidates(const std::vector<Eigen::Vector3f>& segment_points, const PpfModel& ppf,
                                              const CandidateModel& model, const CandidateParams& icp_params,
                                              size_t threads) {
  if (Status s = icp_params.validate(); !s) return s.error();
  if (ppf.model_id() != model.model_id)
    return Error{"ppf: the PPF model is model " + std::to_string(ppf.model_id()) + " but the ICP model is " +
                 std::to_string(model.model_id)};
  if (segment_points.size() < 10)
    return Error{"ppf: the segment has " + std::to_string(segment_points.size()) + " points (need >= 10)"};
  for (size_t i = 0; i < segment_points.size(); ++i)
    if (!segment_points[i].allFinite()) return Error{"ppf: segment point " + std::to_string(i) + " is not finite"};
  const PpfParams& p = ppf.params();
  const PpfModel::Impl& m = ppf.impl();
  std::vector<Eigen::Vector3f> seg;
  for (int i : voxel_subsample(segment_points, p.scene_voxel_fraction * ppf.diameter())) seg.push_back(segment_points[i]);
  if (seg.size() < 10) return std::vector<Candidate>{};
  const auto normals = estimate_normals(seg, p.normal_neighbours, Eigen::Vector3f::Zero());
  const KdTree tree(seg);

  // Section 3.3: voting. Per scene reference point an accumulator over (model reference, angle bin). The
  // references are split into contiguous ranges, one per thread, each with its own accumulator; their votes are
  // joined in reference order, as one thread would have made them.
  struct Vote {
    Pose pose;
    int votes;
  };
  const int n_alpha = static_cast<int>(std::ceil(2 * kPi / p.angle_step_rad));
  constexpr uint32_t kAlphaMask = (1u << PpfModel::Impl::kAlphaBits) - 1;
  const size_t step = static_cast<size_t>(p.scene_reference_sampling);
  const size_t n_refs = (seg.size() + step - 1) / step;
  // The rotation's bin for each difference d = bin_s - (a word's alpha bin): d wrapped round the circle
  // (bins count from -pi, so d is offset by half a turn, n_alpha / 2 bins) and clamped to [0, n_alpha). A table
  // rather than two compares and a clamp per vote. bin_s is at most n_alpha + 1 + n_alpha + n_alpha / 2 + 1 and a
  // word's alpha bin at most kAlphaMask, so `wrap` covers [-kAlphaMask, wrap_top] (index d + kAlphaMask).
  const int32_t wrap_top = 3 * n_alpha + 2;
  std::vector<uint32_t> wrap(static_cast<size_t>(wrap_top) + kAlphaMask + 1);
  for (int32_t d = -static_cast<int32_t>(kAlphaMask); d <= wrap_top; ++d) {
    int32_t bin = d;
    if (bin >= n_alpha) bin -= n_alpha;
    if (bin >= n_alpha) bin -= n_alpha;
    wrap[static_cast<size_t>(d + static_cast<int32_t>(kAlphaMask))] = static_cast<uint32_t>(std::clamp(bin, 0, n_alpha - 1));
  }
  // Each range clears an accumulator of model points x n_alpha ints: ranges of fewer than 64 references do not pay.
  const size_t parts = std::max<size_t>(1, std::min(worker_count(threads), n_refs / 64));
  std::vector<std::vector<Vote>> part_votes(parts);
  parallel_ranges(n_refs, parts, [&](size_t part, size_t begin, size_t end) {
    std::vector<Vote>& votes = part_votes[part];
    std::vector<int> acc(m.points.size() * n_alpha);  // zero between references: only touched cells are reset
    std::vector<uint32_t> touched;
    std::vector<std::pair<size_t, float>> nb;
    for (size_t ref = begin; ref < end; ++ref) {
      const size_t r = ref * step;
      const RefFrame fs(seg[r], normals[r]);
      tree.radius(seg[r], static_cast<float>(ppf.diameter()), nb);
      for (const auto& [i, d2] : nb) {
        uint32_t key;
        if (i == r || !feature_key(seg[r], normals[r], seg[i], normals[i], m, key) || key + 1 >= m.offsets.size())
          continue;
        // The rotation about x taking the model pair onto the scene pair is alpha_s - alpha_m: with both angles
        // binned (Drost et al., section 3.5) its bin is the difference of theirs, wrapped round the circle.
        // Bins count from -pi, so the difference is offset by half a turn (n_alpha / 2 bins); + n_alpha keeps it
        // >= 0.
        const int32_t bin_s = alpha_bin(fs.alpha(seg[i]), p.angle_step_rad) + n_alpha + n_alpha / 2 + 1;  // + 1: see table
        // bin_s - (a word's alpha bin) indexes `wrap` (bounds above; the clamp only keeps a read in the table).
        const uint32_t* bins = wrap.data() + kAlphaMask + std::clamp<int32_t>(bin_s, 0, wrap_top);
        const uint32_t* word = m.table.data() + m.offsets[key];
        const uint32_t* end_word = m.table.data() + m.offsets[key + 1];
        for (; word != end_word; ++word) {
          const uint32_t c = (*word >> PpfModel::Impl::kAlphaBits) * static_cast<uint32_t>(n_alpha) +
                             bins[-static_cast<int32_t>(*word & kAlphaMask)];
          if (acc[c]++ == 0) touched.push_back(c);
        }
      }
      // The cell with the most votes, the lowest index among equals.
      int best_votes = 0;
      uint32_t cell = 0;
      for (uint32_t c : touched) {
        if (acc[c] > best_votes || (acc[c] == best_votes && c < cell)) best_votes = acc[c], cell = c;
        acc[c] = 0;
      }
      touched.clear();
      if (best_votes == 0) continue;
      const size_t mr = cell / n_alpha;
      const double alpha = (static_cast<double>(cell % n_alpha) + 0.5) * p.angle_step_rad - kPi;
      votes.push_back({pose_from(fs, RefFrame(m.points[mr], m.normals[mr]), alpha), best_votes});
    }
  });
  std::vector<Vote> votes;
  for (auto& pv : part_votes) votes.insert(votes.end(), pv.begin(), pv.end());

  // Section 3.4: pose clustering; clusters ranked by their summed votes, represented by their best pose.
  std::stable_sort(votes.begin(), votes.end(), [](const Vote& a, const Vote& b) { return a.votes > b.votes; });
  struct Cluster {
    Pose pose;
    int votes;
  };
  std::vector<Cluster> clusters;
  const double pos_th = p.position_cluster_fraction * ppf.diameter();
  for (const auto& v : votes) {
    bool joined = false;
    for (auto& c : clusters)
      if ((c.pose.t - v.pose.t).norm() < pos_th &&
          Eigen::AngleAxisd(c.pose.R.transpose() * v.pose.R).angle() < p.rotation_cluster_rad) {
        c.votes += v.votes, joined = true;
        break;
      }
    if (!joined) clusters.push_back({v.pose, v.votes});
  }
  std::stable_sort(clusters.begin(), clusters.end(), [](const Cluster& a, const Cluster& b) { return a.votes > b.votes; });
  if (clusters.size() > static_cast<size_t>(p.max_candidates)) clusters.resize(p.max_candidates);

  std::vector<Candidate> out(clusters.size());
  auto prepared = RefineSegment::create(segment_points, icp_params);  // subsampled and searched once for all
  if (!prepared) return prepared.error();
  const Status refined_all = parallel_for_status(
      clusters.size(),
      [&](size_t k) -> Status {
        auto refined = refine_candidate(*prepared, model, clusters[k].pose.orthonormalized(), icp_params);
        if (!refined) return refined.error();
        out[k] = *refined;
        out[k].generator = Generator::PointPairFeatures;
        return {};
      },
      threads);
  if (!refined_all) return refined_all.error();
  std::stable_sort(out.begin(), out.end(), [](const Candidate& a, const Candidate& b) { return a.fitness > b.fitness; });
  return out;
}

}  // namespace hvs::match
