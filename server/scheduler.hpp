#pragma once
// The device side of the service: a bounded queue of verification and recognition jobs and one worker per
// device that owns the evidence engine (and, for recognition, the models' ICP / point-pair tables). Jobs that score independent verdicts (ScorePose, Verify with search "none") on the
// same frame (same pixels, camera and stride) are merged into one device batch: the worker waits at most
// `batch_wait_s` after the first of them for others to join. Scene searches run one request at a time.
// No gRPC here: the service (server/service.cpp) maps JobCode to grpc::StatusCode.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <future>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "pipeline/backend.hpp"
#include "pipeline/recognize.hpp"
#include "server/convert.hpp"
#include "server/model_store.hpp"
#include "verify/verifier.hpp"

namespace hvs::pipeline {
struct Engine;
}

namespace hvs::server {

struct SchedulerParams {
  pipeline::Backend backend = pipeline::Backend::Gpu;  ///< Vulkan, or the CPU reference
  std::string device;           ///< Vulkan device name substring; empty = the best
  int queue_capacity = 64;      ///< jobs waiting for the device; beyond: ResourceExhausted
  double batch_wait_s = 0.002;  ///< how long a mergeable job waits for others to join its batch [s]
  int max_batch_hypotheses = 2048;  ///< hypotheses in one merged batch
  /// The server's settings (`hvs serve --params`): everything of Recognize; for Verify and ScorePose the verdict
  /// thresholds, scene terms and search settings, with the request's options (search, pixel stride, a non-zero
  /// clutter weight, a support plane) over them.
  pipeline::RecognizeSettings settings;
};

enum class JobCode { Ok, InvalidArgument, NotFound, ResourceExhausted, Unavailable, DeadlineExceeded, Cancelled,
                     Internal };
const char* job_code_name(JobCode c);
/// The job code of a pipeline error (core/result.hpp's ErrorCode); once the device is lost, Unavailable.
JobCode job_code_of(ErrorCode c, bool device_lost = false);

using Clock = std::chrono::steady_clock;

struct JobOutput {
  std::vector<HypothesisResult> results;   ///< ranked (verify_hypotheses / verify_scene order)
  std::optional<SceneVerification> scene;  ///< scene search only
  std::shared_ptr<const ModelSet> models;  ///< the set it was verified with
  std::shared_ptr<const pipeline::RecognizedImage> recognition;  ///< a recognition job's result
  double queue_s = 0, verify_s = 0;
  int batch_requests = 1, batch_hypotheses = 0;
  std::string device;
};

struct JobOutcome {
  JobCode code = JobCode::Ok;
  std::string message;
  JobOutput output;
};

struct Job {
  VerifyInput input;                                   ///< a verification (ScorePose, Verify)
  std::shared_ptr<const RecognizeWireInput> recognize;  ///< or, when set, a recognition (Recognize); never merged
  Clock::time_point deadline = Clock::time_point::max();
  std::function<bool()> cancelled;  ///< the caller gave up (checked before the job starts); may be empty
};

/// Counters the metrics read.
struct SchedulerStats {
  std::atomic<uint64_t> batches{0}, merged_requests{0}, jobs_done{0}, jobs_expired{0};
};

class Scheduler {
 public:
  /// Builds the engine for the store's current models (errors: no Vulkan device, pipelines) and starts the
  /// worker. `on_batch(requests, hypotheses, seconds)` is called after every device batch.
  static Result<std::unique_ptr<Scheduler>> start(const SchedulerParams& params, ModelStore& store,
                                                  std::function<void(int, int, double)> on_batch = {});
  ~Scheduler();

  /// Queues a job. Errors (as an outcome, immediately): ResourceExhausted when the queue is full,
  /// Unavailable while draining.
  std::future<JobOutcome> submit(Job job);

  /// Runs `task` on the worker, between batches, with the device engine and the model set it was built for
  /// (pictures for the web view: the renderer lives there). The future holds the task's status; Unavailable
  /// while draining.
  std::future<Status> post(std::function<Status(pipeline::Engine&, const ModelSet&)> task);

  /// Stops taking jobs; the worker finishes those queued, then stops. Idempotent.
  void drain();
  bool draining() const { return draining_; }
  bool device_lost() const { return device_lost_; }
  size_t queue_depth() const;
  const std::string& device() const { return device_name_; }
  const SchedulerStats& stats() const { return stats_; }

 private:
  struct Pending {
    Job job;
    uint64_t frame_hash = 0;
    Clock::time_point enqueued;
    std::promise<JobOutcome> promise;
  };
  Scheduler() = default;
  void run();
  void run_batch(std::vector<std::unique_ptr<Pending>>& batch);
  void run_recognition(Pending& p, Clock::time_point t0);
  Status ensure_engine();

  SchedulerParams params_;
  ModelStore* store_ = nullptr;
  std::function<void(int, int, double)> on_batch_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::unique_ptr<Pending>> queue_;
  struct Task {
    std::function<Status(pipeline::Engine&, const ModelSet&)> fn;
    std::promise<Status> done;
  };
  std::deque<std::unique_ptr<Task>> tasks_;
  std::atomic<bool> draining_{false}, device_lost_{false};
  bool stop_ = false;
  std::thread worker_;
  std::string device_name_ = "cpu";
  SchedulerStats stats_;
  // Worker-owned: the engine and the model set it was built for.
  struct EngineState;
  std::unique_ptr<EngineState> engine_;
};

/// A 64-bit hash of a frame's camera and pixels (merging key; equal frames hash equal).
uint64_t frame_hash(const Frame& frame);

}  // namespace hvs::server
