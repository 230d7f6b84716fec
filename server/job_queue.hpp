#pragma once
// The durable work queue between capture sites and workers (issue 20): a NATS JetStream work-queue stream,
// jobs published with a de-duplicating message id and pulled by a durable consumer, acknowledged after their
// result is out and redelivered after ack_wait when a worker dies. This is the transport only: the job and
// result bodies are hvs.v1 protobuf bytes that the caller encodes (server/convert.hpp).
//
// One JobQueue owns one connection and its JetStream context (single owner, closed on destruction); a Job owns
// its message until it is acknowledged, refused or dropped (dropping it without an answer leaves it to be
// redelivered after ack_wait_s, which is exactly what a killed worker does).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/result.hpp"

namespace hvs::queue {

/// What a connection does: a worker makes the stream and its consumer when missing (its connection may use the
/// JetStream API); a site administers nothing: it publishes its own jobs and pulls its own results from a
/// consumer a worker made for it, with permissions for exactly those subjects (deploy/nats/hub.conf).
enum class Role { Worker, Site };

struct JobQueueParams {
  Role role = Role::Worker;
  std::string url = "nats://127.0.0.1:4222";  ///< the NATS server (or a leaf node) to connect to
  std::string stream = "HVS_JOBS";             ///< the work-queue stream (created when missing)
  std::string subjects = "hvs.jobs.>";         ///< its subjects: a site's jobs are hvs.jobs.<site>
  /// The durable pull consumer fetch() reads: the one all workers share, or a site's results consumer. A worker
  /// makes it when missing; "" = none (a connection that only publishes, as a worker's results stream).
  std::string durable = "hvs-workers";
  /// The subjects the consumer takes ("" = all of `subjects`): a site's results consumer takes hvs.results.<site>.
  std::string filter_subject;
  /// A delivered job not acknowledged within this time goes to another worker [s].
  double ack_wait_s = 60;
  /// A job delivered this often without an acknowledgement is not delivered again (a poison job that kills its
  /// worker); the worker that sees the last delivery reports it.
  int max_deliver = 5;
  /// Publishing the same message id again within this window stores nothing [s] (a site run again after a
  /// crash publishes nothing twice).
  double duplicate_window_s = 24 * 3600;
  int64_t max_bytes = int64_t{8} << 30;  ///< the stream's file storage at most [bytes]
  /// Work-queue retention (a message is deleted when acknowledged). false: limits retention, messages kept for
  /// duplicate_window_s -- an edge site's local stream, which the hub sources and does not acknowledge.
  bool work_queue = true;
  /// The JetStream domain whose API this connection uses ("" = its server's own): a site on a leaf node
  /// publishes into its own domain and reads its results from the hub's.
  std::string domain;
  /// Edge sites: the stream of each of these JetStream domains named `edge_stream` is sourced into this one
  /// (added to the stream's sources when missing), so frames a leaf node stored while the hub was unreachable
  /// reach the workers when the link returns.
  std::vector<std::string> source_domains;
  std::string edge_stream = "HVS_EDGE";
  double timeout_s = 5;                  ///< connect and request timeout [s]
  std::string user, password;            ///< user and password (deploy/nats/hub.conf), or empty
  std::string token;                     ///< a token (--token-file), or empty
  std::string creds_file;                ///< a NATS credentials file (--creds), or empty
  /// Where this connection's replies arrive ("" = "_INBOX"): a site's own prefix, "_INBOX.<site>", lets the
  /// server allow it to subscribe to its own replies only (deploy/nats/hub.conf), not to another site's results.
  std::string inbox_prefix;
  std::string tls_ca;                    ///< PEM CA file: connect with TLS, trusting it (--tls-ca), or empty

  Status validate() const;  ///< names the first bad field
};

/// One delivered job. Move-only; answer it with ack() once its result is published.
class Job {
 public:
  Job(Job&&) noexcept;
  Job& operator=(Job&&) noexcept;
  Job(const Job&) = delete;
  Job& operator=(const Job&) = delete;
  ~Job();

  const std::string& subject() const { return subject_; }
  const std::string& data() const { return data_; }
  const std::string& msg_id() const { return msg_id_; }  ///< the publisher's Nats-Msg-Id ("" without)
  uint64_t delivered() const { return delivered_; }      ///< 1 on the first delivery
  Status ack();  ///< done: the stream deletes it
  Status nak();  ///< give it back for redelivery now
  /// Still working on it: the ack wait starts again (a long recognition is not redelivered meanwhile).
  Status in_progress();

 private:
  friend class JobQueue;
  struct Msg;
  explicit Job(std::unique_ptr<Msg> msg);
  std::unique_ptr<Msg> msg_;
  std::string subject_, data_, msg_id_;
  uint64_t delivered_ = 0;
};

struct Published {
  uint64_t sequence = 0;   ///< the stream's sequence number of the job
  bool duplicate = false;  ///< the message id was stored before: nothing was stored now
};

class JobQueue {
 public:
  /// Connects (ErrorCode::Io when the server cannot be reached); a worker makes sure the stream and the durable
  /// consumer exist with these settings (created when missing; an existing stream is kept as it is).
  static Result<std::unique_ptr<JobQueue>> open(const JobQueueParams& params);
  ~JobQueue();
  JobQueue(const JobQueue&) = delete;
  JobQueue& operator=(const JobQueue&) = delete;

  /// Publishes one job on `subject` (inside the stream's subjects) with its de-duplicating message id. A subject
  /// this connection may not publish to is ErrorCode::InvalidArgument "permission denied: ..." with the server's
  /// words (the server refuses it asynchronously; the publish waits timeout_s for the refusal or the ack).
  Result<Published> publish(const std::string& subject, const std::string& data, const std::string& msg_id);
  /// Up to `max` jobs, waiting at most timeout_s for the first; an empty list when there is none.
  Result<std::vector<Job>> fetch(int max, double timeout_s);
  /// Jobs stored in the stream (published and not yet acknowledged).
  Result<uint64_t> pending();
  /// Makes the durable consumer `durable` over `filter_subject` when missing (explicit acks, delivered until
  /// acknowledged: a site's results are never dropped). Workers make a site's results consumer with this
  /// before its first result, so a site reads from a consumer it cannot reconfigure.
  Status ensure_consumer(const std::string& durable, const std::string& filter_subject);
  /// The consumer's deliveries at most, as the server has it (an existing consumer keeps its own setting,
  /// whatever the params say); -1 = unlimited or no consumer.
  int max_deliver() const;
  /// The largest message the server takes [bytes] (its max_payload).
  int64_t max_payload() const;

  struct Impl;  ///< opaque: the connection, its JetStream context and its pull subscription

 private:
  explicit JobQueue(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace hvs::queue
