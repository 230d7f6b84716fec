// Test helper (not a test): uploads the room of scan_world.hpp to a running `hvs serve` as model 900 and streams
// one scan with a new box in it. The browser test runs it while the page is open. Usage: scan_once HOST:PORT
#include <cstdio>

#include "server/client.hpp"
#include "server/convert.hpp"
#include "server/model_store.hpp"
#include "tests/server/scan_world.hpp"

int main(int argc, char** argv) {
  using namespace hvs;
  using namespace hvs::server;
  if (argc != 2) return std::fprintf(stderr, "usage: scan_once HOST:PORT\n"), 2;
  ChannelOptions o;
  o.target = argv[1];
  auto stub = v1::HypothesisVerifier::NewStub(make_channel(o));
  const test::Box room{{0, 0, 0}, {10, 8, 3}};
  const std::string ply = test::room_ply(room);
  {
    grpc::ClientContext ctx;
    prepare_context(ctx, o, 30);
    v1::ModelInfo info;
    auto w = stub->UploadModel(&ctx, &info);
    v1::ModelChunk c;
    c.mutable_header()->set_class_id("900");
    c.mutable_header()->set_format("ply");
    c.mutable_header()->set_sha256(sha256_hex(ply));
    w->Write(c);
    v1::ModelChunk d;
    d.set_data(ply);
    w->Write(d);
    w->WritesDone();
    if (grpc::Status st = w->Finish(); !st.ok())
      return std::fprintf(stderr, "scan_once: upload: %s\n", st.error_message().c_str()), 1;
  }
  grpc::ClientContext ctx;
  prepare_context(ctx, o, 60);
  auto s = stub->ScanStream(&ctx);
  const Eigen::Vector3d sensor(2.0, 4.0, 0.5);
  v1::ScanRequest r;
  r.set_scan_id("scan_once");
  r.set_world_class_id("900");
  to_proto(test::cast_scan(sensor, room, {{{4.0, 3.5, 0.0}, {4.6, 4.2, 0.9}}}, 360, 90), r.mutable_cloud());
  to_proto(Pose{Eigen::Matrix3d::Identity(), sensor}, r.mutable_sensor_pose());
  r.set_cluster_tolerance_m(0.3);
  s->Write(r);
  s->WritesDone();
  v1::ScanResponse res;
  const bool got = s->Read(&res);
  const grpc::Status st = s->Finish();
  if (!got || !st.ok() || res.error_code())
    return std::fprintf(stderr, "scan_once: %s %s\n", st.error_message().c_str(), res.error_message().c_str()), 1;
  std::printf("scan_once: %u new points in %d cluster(s)\n", res.new_points(), res.clusters_size());
  return res.new_points() > 0 ? 0 : 1;
}
