// core -> protobuf (server/convert.hpp); the other direction, with its checks, is convert.cpp.
#include <Eigen/Geometry>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "server/convert.hpp"

namespace hvs::server {

// ---- core -> protobuf ---------------------------------------------------------------------------------------

void to_proto(const Pose& pose, v1::RigidTransform* out) {
  out->clear_r();
  out->clear_t();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out->add_r(pose.R(i, j));
  for (int i = 0; i < 3; ++i) out->add_t(pose.t(i));
}

void to_proto(const Pose& pose, v1::Pose* out) {
  const Eigen::Quaterniond q(pose.R);
  out->mutable_orientation()->set_x(q.x());
  out->mutable_orientation()->set_y(q.y());
  out->mutable_orientation()->set_z(q.z());
  out->mutable_orientation()->set_w(q.w());
  out->mutable_position()->set_x(pose.t.x());
  out->mutable_position()->set_y(pose.t.y());
  out->mutable_position()->set_z(pose.t.z());
}

void to_proto(const HypothesisResult& r, const WireHypothesis& from, const std::vector<std::string>& site_names,
              bool scene_search, int pixel_stride, v1::Verification* out) {
  out->set_index(r.index);
  out->set_detection_id(from.detection_id);
  out->set_result_index(from.result);
  out->set_class_id(class_id_of(r.hypothesis.model_id));
  to_proto(r.hypothesis.T_cam_model, out->mutable_transform());
  out->set_prior_score(r.hypothesis.prior_score);
  const Verdict& v = r.verdict;
  out->set_accepted(v.accepted);
  out->set_reason(reason_name(v.reason));
  out->set_detail(v.detail);
  out->set_score(v.score);
  out->set_inlier_fraction(v.inlier_fraction);
  out->set_conflict_fraction(v.conflict_fraction);
  out->set_hue_consistency(v.hue_consistency);
  out->set_hue_agreement(v.hue_agreement);
  out->set_min_site_ncc(v.min_site_ncc);
  out->set_sites_visible(v.sites_visible);
  out->set_marginal(std::isfinite(r.marginal) ? r.marginal : 0.0);
  out->set_passed_alone(scene_search ? r.passed_alone : v.accepted);
  for (int o : r.collides_with) out->add_collides_with(o);
  out->set_result_score(v.accepted ? bop_result_score(r, scene_search, pixel_stride) : 0.0);
  out->set_coarse_stride(r.coarse_stride);
  const HypothesisEvidence& e = r.evidence;
  v1::Cues* c = out->mutable_cues();
  c->set_rendered_px(e.rendered_px);
  c->set_no_depth_px(e.no_depth_px);
  c->set_inlier_px(e.inlier_px);
  c->set_occluded_px(e.occluded_px);
  c->set_conflict_px(e.conflict_px);
  c->set_hue_px(e.hue_px);
  c->set_hue_agree_px(e.hue_agree_px);
  c->set_gray_px(e.gray_px);
  c->set_hue_sum(e.hue_sum);
  c->set_gray_sum(e.gray_sum);
  c->set_score_sum(e.score_sum);
  c->set_photometric(e.photometric);
  for (const SiteEvidence& s : e.sites) {
    v1::SiteCue* sc = c->add_sites();
    if (s.site >= 0 && s.site < static_cast<int>(site_names.size())) sc->set_name(site_names[s.site]);
    sc->set_visible(s.visible());
    sc->set_ncc(s.ncc);
    sc->set_u(s.u);
    sc->set_v(s.v);
  }
}

void to_proto(const SceneVerification& s, const std::vector<WireHypothesis>& hyps, v1::VerifiedScene* out) {
  for (size_t i = 0; i < s.search.in.size() && i < hyps.size(); ++i)
    if (s.search.in[i]) out->add_members(static_cast<int>(i));
  out->set_score(s.search.score);
  v1::SceneTerms* t = out->mutable_terms();
  t->set_explained(s.search.terms.explained);
  t->set_conflict(s.search.terms.conflict);
  t->set_clutter(s.search.terms.clutter);
  t->set_duplicity(s.search.terms.duplicity);
  t->set_floating(s.search.terms.floating);
  t->set_consistent(s.search.terms.consistent);
  for (const Collision& c : s.problem.collisions) {
    v1::Collision* pc = out->add_collisions();
    pc->set_a(c.a);
    pc->set_b(c.b);
    if (std::isfinite(c.depth_m)) pc->set_depth_m(c.depth_m);
  }
  out->set_evaluations(s.search.evaluations);
  out->set_search_s(s.search.seconds);
  if (s.problem.support) {
    out->set_has_support(true);
    out->mutable_support_normal()->set_x(s.problem.support->normal.x());
    out->mutable_support_normal()->set_y(s.problem.support->normal.y());
    out->mutable_support_normal()->set_z(s.problem.support->normal.z());
    out->set_support_offset(s.problem.support->d);
  }
}

Status to_proto(const Frame& frame, const std::string& frame_id, const FrameEncoding& enc, v1::Frame* out) {
  const Camera& c = frame.camera;
  out->mutable_header()->set_frame_id(frame_id);
  v1::CameraInfo* ci = out->mutable_camera_info();
  ci->set_width(static_cast<uint32_t>(c.width));
  ci->set_height(static_cast<uint32_t>(c.height));
  ci->set_distortion_model("plumb_bob");
  for (int i = 0; i < 5; ++i) ci->add_d(0.0);
  for (double k : {c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0}) ci->add_k(k);
  for (double r : {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0}) ci->add_r(r);
  for (double p : {c.fx, 0.0, c.cx, 0.0, 0.0, c.fy, c.cy, 0.0, 0.0, 0.0, 1.0, 0.0}) ci->add_p(p);
  const int w = frame.depth.width, h = frame.depth.height;
  if (enc.depth_png) {
    if (!(enc.depth_unit_m > 0)) return Error{"depth_unit_m must be > 0"};
    cv::Mat m(h, w, CV_16UC1);
    for (int v = 0; v < h; ++v)
      for (int u = 0; u < w; ++u)
        m.at<uint16_t>(v, u) = static_cast<uint16_t>(
            std::clamp(std::lround(frame.depth.at(u, v) / enc.depth_unit_m), 0L, 65535L));
    std::vector<uchar> bytes;
    if (!cv::imencode(".png", m, bytes)) return Error{"cannot encode the depth image as PNG"};
    out->mutable_depth()->mutable_compressed()->set_format("16UC1; png compressed");
    out->mutable_depth()->mutable_compressed()->set_data(bytes.data(), bytes.size());
    out->set_depth_unit_m(enc.depth_unit_m);
  } else {
    v1::Image* im = out->mutable_depth()->mutable_raw();
    im->set_width(static_cast<uint32_t>(w));
    im->set_height(static_cast<uint32_t>(h));
    im->set_encoding("32FC1");
    im->set_step(static_cast<uint32_t>(4 * w));
    im->set_data(frame.depth.data.data(), frame.depth.data.size() * sizeof(float));
  }
  if (!frame.color.empty()) {
    const int cw = frame.color.width, chh = frame.color.height;
    if (enc.color_png) {
      cv::Mat m(chh, cw, CV_8UC3);
      for (int v = 0; v < chh; ++v)
        for (int u = 0; u < cw; ++u) {
          const Rgb8 p = frame.color.at(u, v);
          m.at<cv::Vec3b>(v, u) = cv::Vec3b(p.b, p.g, p.r);
        }
      std::vector<uchar> bytes;
      if (!cv::imencode(".png", m, bytes)) return Error{"cannot encode the colour image as PNG"};
      out->mutable_color()->mutable_compressed()->set_format("png");
      out->mutable_color()->mutable_compressed()->set_data(bytes.data(), bytes.size());
    } else {
      v1::Image* im = out->mutable_color()->mutable_raw();
      im->set_width(static_cast<uint32_t>(cw));
      im->set_height(static_cast<uint32_t>(chh));
      im->set_encoding("rgb8");
      im->set_step(static_cast<uint32_t>(3 * cw));
      im->set_data(frame.color.data.data(), frame.color.data.size() * sizeof(Rgb8));
    }
  }
  return {};
}

void to_proto(const Hypothesis& h, const std::string& id, v1::Detection3D* out) {
  out->set_id(id);
  v1::ObjectHypothesisWithPose* r = out->add_results();
  r->mutable_hypothesis()->set_class_id(std::to_string(h.model_id));
  r->mutable_hypothesis()->set_score(h.prior_score);
  to_proto(h.T_cam_model, r->mutable_pose()->mutable_pose());
  to_proto(h.T_cam_model, r->mutable_transform());
}

void to_proto(const std::vector<Eigen::Vector3f>& points, v1::PointCloud2* out) {
  out->set_height(1);
  out->set_width(static_cast<uint32_t>(points.size()));
  const char* names[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    v1::PointField* f = out->add_fields();
    f->set_name(names[a]);
    f->set_offset(static_cast<uint32_t>(4 * a));
    f->set_datatype(7);
    f->set_count(1);
  }
  out->set_point_step(12);
  out->set_row_step(static_cast<uint32_t>(12 * points.size()));
  out->set_is_dense(true);
  std::string data(12 * points.size(), '\0');
  for (size_t i = 0; i < points.size(); ++i) std::memcpy(&data[12 * i], points[i].data(), 12);
  out->set_data(std::move(data));
}

}  // namespace hvs::server
