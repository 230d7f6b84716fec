// The outcomes of jobs as hvs.v1 responses (server/responses.hpp).
#include "server/responses.hpp"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "pipeline/scene_export.hpp"

namespace hvs::server {
namespace {

using nlohmann::json;

void vector_to_proto(const Eigen::Vector3d& v, v1::Vector3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

}  // namespace

void fill_recognize_response(const RecognizeWireInput& in, const JobOutput& out, v1::RecognizeResponse* res) {
  const pipeline::RecognizedImage& im = *out.recognition;
  res->set_request_id(in.request_id);
  res->set_frame_id(in.frame_id);
  res->set_device(out.device);
  res->set_segmentation(im.method);
  res->set_candidates(static_cast<uint32_t>(im.candidates.size()));
  for (const std::string& w : im.warnings) res->add_warnings(w);
  static const std::vector<std::string> no_sites;
  for (const HypothesisResult& r : im.results) {
    if (!r.verdict.accepted) continue;
    const pipeline::CandidateRecord& c = im.candidates[r.index];
    const StoredModel* m = out.models->find(r.hypothesis.model_id);
    v1::Detection3D* d = res->add_detections();
    d->set_id("candidate_" + std::to_string(r.index));
    d->mutable_header()->set_frame_id(in.frame_id);
    v1::ObjectHypothesisWithPose* h = d->add_results();
    h->mutable_hypothesis()->set_class_id(class_id_of(r.hypothesis.model_id));
    h->mutable_hypothesis()->set_score(c.score);
    to_proto(r.hypothesis.T_cam_model, h->mutable_pose()->mutable_pose());
    to_proto(r.hypothesis.T_cam_model, h->mutable_transform());
    if (m) {  // the model's box at the pose
      const OrientedBox& box = m->model.obb;
      Pose center;
      center.R = r.hypothesis.T_cam_model.R * box.axes;
      center.t = r.hypothesis.T_cam_model * box.center;
      to_proto(center, d->mutable_bbox()->mutable_center());
      vector_to_proto(2 * box.half_extents, d->mutable_bbox()->mutable_size());
    }
    WireHypothesis from;
    from.hypothesis = r.hypothesis;
    from.detection_id = d->id();
    to_proto(r, from, m ? m->site_names : no_sites, true, 1, res->add_verifications());
  }
  if (im.verification.scene) {
    const pipeline::SceneRecord& s = *im.verification.scene;
    v1::VerifiedScene* vs = res->mutable_scene();
    for (int i : s.members) vs->add_members(i);
    vs->set_score(s.score);
    v1::SceneTerms* t = vs->mutable_terms();
    t->set_explained(s.terms.explained);
    t->set_conflict(s.terms.conflict);
    t->set_clutter(s.terms.clutter);
    t->set_duplicity(s.terms.duplicity);
    t->set_floating(s.terms.floating);
    t->set_consistent(s.terms.consistent);
    for (const Collision& sc : s.collisions) {
      v1::Collision* c = vs->add_collisions();
      c->set_a(sc.a);
      c->set_b(sc.b);
      if (std::isfinite(sc.depth_m)) c->set_depth_m(sc.depth_m);
    }
    vs->set_evaluations(s.evaluations);
    vs->set_search_s(s.search_s);
    if (s.support) {
      vs->set_has_support(true);
      vector_to_proto(s.support->normal, vs->mutable_support_normal());
      vs->set_support_offset(s.support->d);
    }
  }
  for (size_t k = 0; k < im.segments.size(); ++k) {
    const match::Segment& g = im.segments[k];
    v1::Segment* s = res->add_segments();
    s->set_id(static_cast<int>(k));
    s->set_pixels(static_cast<uint32_t>(g.pixels.size()));
    s->set_points(static_cast<uint32_t>(g.points.size()));
    s->mutable_rect()->set_x_offset(static_cast<uint32_t>(g.rect.u0));
    s->mutable_rect()->set_y_offset(static_cast<uint32_t>(g.rect.v0));
    s->mutable_rect()->set_width(static_cast<uint32_t>(g.rect.width));
    s->mutable_rect()->set_height(static_cast<uint32_t>(g.rect.height));
    if (k < im.centroids.size()) vector_to_proto(im.centroids[k], s->mutable_centroid());
    s->set_left_over_from(k < im.parents.size() ? im.parents[k] : -1);
  }
  if (im.plane) {
    res->set_has_support(true);
    vector_to_proto(im.plane->normal, res->mutable_support_normal());
    res->set_support_offset(im.plane->d);
  }
  v1::RecognizeTiming* t = res->mutable_timing();
  t->set_queue_s(out.queue_s);
  t->set_segment_s(im.segment_s);
  t->set_candidates_s(im.candidates_s);
  t->set_verify_s(im.verify_s);
  if (in.return_scene_glb) {
    pipeline::ExportNaming naming;
    naming.key = "candidate";
    naming.more = [&](const HypothesisResult& r, json& ex) {
      ex["score"] = im.candidates[r.index].score;
      ex["segment"] = im.candidates[r.index].segment;
    };
    const std::vector<pipeline::ExportObject> objects = pipeline::accepted_objects(
        im.results,
        [&](int id) -> const Model* {
          const StoredModel* m = out.models->find(id);
          return m ? &m->model : nullptr;
        },
        naming, true);
    json sx = {{"frame_id", in.frame_id}, {"request_id", in.request_id}, {"accepted", objects.size()},
               {"segments", im.segments.size()}, {"candidates", im.candidates.size()}};
    if (im.verification.scene) sx["scene_score"] = im.verification.scene->score;
    if (auto bytes = pipeline::encode_scene_glb(in.frame, objects, sx)) res->set_scene_glb(bytes->data(), bytes->size());
  }
}


void fill_verify_response(const VerifyInput& in, const JobOutput& out, v1::VerifyResponse* res) {
  res->set_request_id(in.request_id);
  res->set_frame_id(in.frame_id);
  res->set_device(out.device);
  const bool scene = out.scene.has_value();
  static const std::vector<std::string> no_sites;
  for (const HypothesisResult& r : out.results) {
    const StoredModel* m = out.models->find(r.hypothesis.model_id);
    to_proto(r, in.hypotheses[r.index], m ? m->site_names : no_sites, scene, in.options.pixel_stride,
             res->add_verifications());
  }
  if (scene) to_proto(*out.scene, in.hypotheses, res->mutable_scene());
  v1::Timing* t = res->mutable_timing();
  t->set_queue_s(out.queue_s);
  t->set_verify_s(out.verify_s);
  t->set_batch_requests(out.batch_requests);
  t->set_batch_hypotheses(out.batch_hypotheses);
  if (in.options.return_scene_glb) {
    pipeline::ExportNaming naming;  // "index": the hypothesis's place in the request
    naming.more = [&](const HypothesisResult& r, json& ex) { ex["detection_id"] = in.hypotheses[r.index].detection_id; };
    const std::vector<pipeline::ExportObject> objects = pipeline::accepted_objects(
        out.results,
        [&](int id) -> const Model* {
          const StoredModel* m = out.models->find(id);
          return m ? &m->model : nullptr;
        },
        naming, scene);
    json sx = {{"frame_id", in.frame_id}, {"request_id", in.request_id}, {"accepted", objects.size()}};
    if (scene) sx["scene_score"] = out.scene->search.score;
    if (auto bytes = pipeline::encode_scene_glb(in.frame, objects, sx)) res->set_scene_glb(bytes->data(), bytes->size());
  }
}

}  // namespace hvs::server
