#pragma once
// What the service tests share: the demo and LM-O requests built from the files, stubs, status checks.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "core/bop.hpp"
#include "server/client.hpp"
#include "server/convert.hpp"
#include "server/model_store.hpp"
#include "tests/support/cli.hpp"
#include "tests/support/http.hpp"
#include "tests/support/server_process.hpp"

namespace hvs::test {

namespace fs = std::filesystem;

inline const std::string kDemo = std::string(HVS_SOURCE_DIR) + "/assets/demo";
inline const std::string kLmo = std::string(HVS_SHARED_DATA) + "/bop_lmo_sample";

/// A whole file as bytes ("" when it cannot be read).
inline std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline std::unique_ptr<v1::HypothesisVerifier::Stub> stub_for(const std::string& address,
                                                                      server::ChannelOptions o = {}) {
  o.target = address;
  return v1::HypothesisVerifier::NewStub(server::make_channel(o));
}

/// A Verify request for one image of a BOP dataset with all its CSV rows (those of `only_obj` when >= 0).
inline v1::VerifyRequest dataset_request(const std::string& root, const std::string& csv, int scene, int im,
                                                 int only_obj = -1, const std::string& search = "exhaustive") {
  v1::VerifyRequest req;
  auto ds = open_bop_dataset(root);
  EXPECT_TRUE(ds.ok()) << ds.message();
  if (!ds) return req;
  auto frame = load_bop_frame(*ds, scene, im);
  EXPECT_TRUE(frame.ok()) << frame.message();
  auto rows = read_bop_results(csv);
  EXPECT_TRUE(rows.ok()) << rows.message();
  if (!frame || !rows) return req;
  EXPECT_TRUE(server::to_proto(*frame, "frame", {}, req.mutable_frame()).ok());
  for (const BopResultRow& r : rows->rows)
    if (r.scene_id == scene && r.im_id == im && (only_obj < 0 || r.hypothesis.model_id == only_obj))
      server::to_proto(r.hypothesis, "line_" + std::to_string(r.line), req.add_detections());
  req.mutable_options()->set_search(search);
  return req;
}

inline v1::VerifyRequest demo_request(const std::string& search = "exhaustive") {
  return dataset_request(kDemo, kDemo + "/hypotheses.csv", 1, 1, -1, search);
}

inline grpc::Status call_verify(v1::HypothesisVerifier::Stub& stub, const v1::VerifyRequest& req,
                                v1::VerifyResponse* res, double deadline_s = 120,
                                const server::ChannelOptions& o = {}) {
  grpc::ClientContext ctx;
  server::prepare_context(ctx, o, deadline_s);
  return stub.Verify(&ctx, req, res);
}

inline grpc::Status call_list(v1::HypothesisVerifier::Stub& stub, v1::ListModelsResponse* res,
                              const server::ChannelOptions& o = {}) {
  grpc::ClientContext ctx;
  server::prepare_context(ctx, o, 30);
  return stub.ListModels(&ctx, {}, res);
}

/// The demo frame as a RecognizeRequest, its depth moved by up to +-1 mm per pixel when `seed` > 0 (another
/// capture of the same scene), with or without its before frame.
inline v1::RecognizeRequest demo_recognize_request(unsigned seed, bool with_before, const std::string& id) {
  v1::RecognizeRequest req;
  auto ds = open_bop_dataset(kDemo);
  EXPECT_TRUE(ds.ok());
  auto frame = load_bop_frame(*ds, 1, 1);
  EXPECT_TRUE(frame.ok());
  if (seed > 0) {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> step(-1, 1);
    for (float& d : frame->depth.data)
      if (d > 0) d += 0.001f * static_cast<float>(step(rng));
  }
  req.set_request_id(id);
  EXPECT_TRUE(server::to_proto(*frame, id, {}, req.mutable_frame()).ok());
  if (with_before) {
    auto before = read_depth_png(kDemo + "/test/000001/depth_before/000001.png", 1.0);
    EXPECT_TRUE(before.ok());
    Frame b;
    b.camera = frame->camera;
    b.depth = std::move(*before);
    EXPECT_TRUE(server::to_proto(b, id + "_before", {}, req.mutable_before()).ok());
  }
  return req;
}

/// UploadModel with `bytes` in 64 KiB chunks after the header.
inline grpc::Status upload_model(v1::HypothesisVerifier::Stub& stub, const std::string& class_id,
                                 const std::string& format, const std::string& bytes, v1::ModelInfo* info,
                                 const server::ChannelOptions& o = {}) {
  grpc::ClientContext ctx;
  server::prepare_context(ctx, o, 60);
  auto w = stub.UploadModel(&ctx, info);
  v1::ModelChunk c;
  c.mutable_header()->set_class_id(class_id);
  c.mutable_header()->set_format(format);
  c.mutable_header()->set_total_bytes(bytes.size());
  w->Write(c);
  for (size_t off = 0; off < bytes.size(); off += 65536) {
    v1::ModelChunk d;
    d.set_data(bytes.substr(off, 65536));
    w->Write(d);
  }
  w->WritesDone();
  return w->Finish();
}

/// A GLB whose one buffer is the external file `uri` of `byte_length` bytes (no BIN chunk), with a triangle mesh
/// over its first 36 bytes: the form of issue 16's upload, which made the server read /etc/passwd.
inline std::string glb_with_external_buffer(const std::string& uri, size_t byte_length) {
  std::string js = R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
                   R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
                   R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}],)"
                   R"("bufferViews":[{"buffer":0,"byteLength":36}],"buffers":[{"byteLength":)" +
                   std::to_string(byte_length) + R"(,"uri":")" + uri + R"("}]})";
  while (js.size() % 4) js += ' ';
  auto u32 = [](uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
  return "glTF" + u32(2) + u32(static_cast<uint32_t>(12 + 8 + js.size())) + u32(static_cast<uint32_t>(js.size())) +
         u32(0x4E4F534Au) + js;
}

/// Every file of a folder with its SHA-256, in name order: what must not change when an upload is refused.
inline std::vector<std::string> folder_digest(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir))
    out.push_back(e.path().filename().string() + " " + server::sha256_hex(read_text(e.path())));
  std::sort(out.begin(), out.end());
  return out;
}


}  // namespace hvs::test
