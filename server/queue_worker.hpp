#pragma once
// The worker side of the capture sites' queue (`hvs worker`, issue 20): threads that pull hvs.v1.QueueJob
// messages from the jobs stream, run each as the service runs a Verify or Recognize call (the same Scheduler,
// models, conversion and responses: server/responses.hpp), publish an hvs.v1.QueueResult on the site's results
// subject and only then acknowledge the job. A worker that dies before the acknowledgement leaves its job to be
// redelivered after the ack wait; the result's message id (the job's) makes a second result of the same job
// store nothing.
//
// What a job cannot be (not a QueueJob, a site name that is not its subject's, an undecodable frame, a model
// the worker lacks) is answered with an error result and acknowledged: it is never redelivered. A job on its
// last delivery (the consumer's max_deliver) is not run again but answered with ABORTED, so a job that kills
// its workers ends as a reported error, not silently.
#include <atomic>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "core/result.hpp"
#include "server/convert.hpp"
#include "server/job_queue.hpp"
#include "server/metrics.hpp"
#include "server/model_store.hpp"
#include "server/scheduler.hpp"

namespace hvs::v1 {
class QueueResult;
}

namespace hvs::server {

struct QueueWorkerParams {
  queue::JobQueueParams jobs;     ///< the jobs stream and the workers' consumer (made when missing)
  std::string results_stream = "HVS_RESULTS";  ///< results of site S on hvs.results.S (made when missing)
  int concurrency = 1;            ///< jobs in flight at once, one connection and thread each
  double poll_s = 0.5;            ///< a fetch waits this long before looking for a drain [s]
  double job_timeout_s = 600;     ///< a job still running after this is answered DEADLINE_EXCEEDED [s]
  std::string name;               ///< this worker in its results; "" = host:pid
  RequestLimits limits;           ///< as the service's (frame size, hypotheses)

  Status validate() const;
};

class QueueWorker {
 public:
  /// Connects (each thread its own connection, plus one for results), makes the streams and the consumer when
  /// missing, and starts the threads. The store, scheduler and metrics must outlive the worker.
  static Result<std::unique_ptr<QueueWorker>> start(const QueueWorkerParams& params, ModelStore& store,
                                                    Scheduler& scheduler, MetricsRegistry& metrics);
  ~QueueWorker();

  /// Takes no new job; the jobs in flight finish, are published and acknowledged. Idempotent.
  void drain();
  /// Waits until every thread has stopped (after drain()).
  void join();
  int in_flight() const { return in_flight_; }
  /// The jobs consumer's max_deliver as the server has it (it may predate this worker's settings).
  int consumer_max_deliver() const { return connections_.empty() ? -1 : connections_.front()->max_deliver(); }
  const std::string& name() const { return params_.name; }

 private:
  QueueWorker(const QueueWorkerParams& params, ModelStore& store, Scheduler& scheduler, MetricsRegistry& metrics);
  void run(queue::JobQueue& jobs);
  void handle(queue::Job& job, const queue::JobQueue& jobs);
  /// The result of one job, ready to publish (error_code set on failure).
  void answer(queue::Job& job, const std::string& site, const queue::JobQueue& jobs, v1::QueueResult& out);
  /// Publishes on the site's results subject (its consumer made first), retrying while the server is away.
  Status publish_result(const std::string& site, const std::string& id, const std::string& bytes);

  QueueWorkerParams params_;
  ModelStore& store_;
  Scheduler& scheduler_;
  std::vector<std::unique_ptr<queue::JobQueue>> connections_;
  std::unique_ptr<queue::JobQueue> results_;
  std::mutex results_mutex_;
  std::set<std::string> sites_with_consumer_;
  std::vector<std::thread> threads_;
  std::atomic<bool> draining_{false};
  std::atomic<int> in_flight_{0};
  Counter *done_, *failed_, *redelivered_, *abandoned_;
  Histogram* seconds_;
  Gauge* in_flight_gauge_;
};

/// A site's name: 1-64 letters, digits, '-' and '_' (one subject token, and the name of its results consumer).
bool valid_site_name(const std::string& s);

/// "hvs.jobs.site-a" -> "site-a": the last token of a job subject, the site it came from ("" when none).
std::string site_of_subject(const std::string& subject);

}  // namespace hvs::server
