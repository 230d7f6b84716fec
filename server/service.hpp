#pragma once
// The gRPC service hvs.v1.HypothesisVerifier: a thin transport layer. Each handler checks the token,
// converts the request (server/convert.hpp), hands device work to the Scheduler and converts the outcome
// back; every call is counted in the metrics and written as one JSON line to the access log.
#include <atomic>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>

#include "hvs/v1/verifier.grpc.pb.h"
#include "server/convert.hpp"
#include "server/metrics.hpp"
#include "server/model_store.hpp"
#include "server/scheduler.hpp"

namespace hvs::server {

struct ServiceParams {
  RequestLimits limits;
  std::string token;              ///< bearer token; empty = none required
  double default_deadline_s = 120;  ///< for calls that arrive without a deadline [s]
  double stream_idle_poll_s = 0.02; ///< how often waiting handlers look for cancellation [s]
};

/// One JSON object per line: time, method, code, seconds, request id, peer, hypotheses, error.
class AccessLog {
 public:
  explicit AccessLog(FILE* out) : out_(out) {}
  void write(const std::string& json_line);

 private:
  std::mutex mutex_;
  FILE* out_;
};

/// Who watches the verified world (the web view): told about every verified or recognised frame and labelled scan.
/// Called on the RPC threads, after the response is built; must be quick and thread-safe.
class ViewSink {
 public:
  virtual ~ViewSink() = default;
  virtual void frame_verified(const VerifyInput& in, const JobOutput& out, uint64_t sequence) = 0;
  /// A recognised frame (Recognize, RecognizeStream): out.recognition holds segments, candidates and objects.
  virtual void frame_recognized(const RecognizeWireInput& in, const JobOutput& out, uint64_t sequence) = 0;
  virtual void scan_labelled(const ScanInput& in, const std::string& world_class_id,
                             const v1::ScanResponse& res) = 0;
};

class VerifierService final : public v1::HypothesisVerifier::Service {
 public:
  VerifierService(ServiceParams params, ModelStore& store, Scheduler& scheduler, MetricsRegistry& metrics,
                  AccessLog* log);

  /// New calls get UNAVAILABLE; running streams end after their current frame.
  void set_draining() { draining_ = true; }
  bool draining() const { return draining_; }
  /// Every verified frame and labelled scan is shown to `view` (may be null). Set before serving.
  void set_view(ViewSink* view) { view_ = view; }
  /// Calls being handled now.
  int in_flight() const { return in_flight_; }

  grpc::Status Verify(grpc::ServerContext* ctx, const v1::VerifyRequest* req, v1::VerifyResponse* res) override;
  grpc::Status VerifyStream(grpc::ServerContext* ctx,
                            grpc::ServerReaderWriter<v1::StreamResult, v1::VerifyRequest>* stream) override;
  grpc::Status ScorePose(grpc::ServerContext* ctx, const v1::ScorePoseRequest* req,
                         v1::ScorePoseResponse* res) override;
  grpc::Status ScanStream(grpc::ServerContext* ctx,
                          grpc::ServerReaderWriter<v1::ScanResponse, v1::ScanRequest>* stream) override;
  grpc::Status Recognize(grpc::ServerContext* ctx, const v1::RecognizeRequest* req,
                         v1::RecognizeResponse* res) override;
  grpc::Status RecognizeStream(grpc::ServerContext* ctx,
                               grpc::ServerReaderWriter<v1::RecognizeStreamResult, v1::RecognizeRequest>* stream) override;
  grpc::Status UploadModel(grpc::ServerContext* ctx, grpc::ServerReader<v1::ModelChunk>* reader,
                           v1::ModelInfo* res) override;
  grpc::Status ListModels(grpc::ServerContext* ctx, const v1::ListModelsRequest* req,
                          v1::ListModelsResponse* res) override;

 private:
  struct Call;
  grpc::Status admit(grpc::ServerContext* ctx) const;
  /// Runs a verification job and waits for it, honouring the call's deadline and cancellation.
  JobOutcome run_job(grpc::ServerContext* ctx, VerifyInput input);
  JobOutcome run_job(grpc::ServerContext* ctx, Job job);
  /// Recognize and each frame of RecognizeStream: check the models, run the job, fill the response.
  grpc::Status recognize_one(grpc::ServerContext* ctx, const RecognizeWireInput& in, v1::RecognizeResponse* res,
                             uint64_t sequence);
  grpc::Status check_models(const std::vector<WireHypothesis>& hyps) const;

  ServiceParams params_;
  ModelStore& store_;
  Scheduler& scheduler_;
  MetricsRegistry& metrics_;
  AccessLog* log_;
  ViewSink* view_ = nullptr;
  std::atomic<bool> draining_{false};
  std::atomic<int> in_flight_{0};
};

/// Constant-time comparison (of SHA-256 digests, so the time depends on neither content nor length).
bool token_matches(const std::string& given, const std::string& expected);

/// "2026-12-14T17:40:00.123Z": UTC now, for logs and the web view's state.
std::string utc_timestamp();

grpc::StatusCode to_grpc(JobCode c);
grpc::StatusCode to_grpc(WireCode c);

}  // namespace hvs::server
