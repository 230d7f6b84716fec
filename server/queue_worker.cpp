#include "server/queue_worker.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "hvs/v1/messages.pb.h"
#include "server/responses.hpp"
#include "server/service.hpp"

namespace hvs::server {
namespace {

using Seconds = std::chrono::duration<double>;

double since(Clock::time_point t) { return Seconds(Clock::now() - t).count(); }

std::string default_name() {
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  return std::string(host) + ":" + std::to_string(getpid());
}

}  // namespace

bool valid_site_name(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_')) return false;
  return true;
}

std::string site_of_subject(const std::string& subject) {
  const size_t dot = subject.rfind('.');
  return dot == std::string::npos ? "" : subject.substr(dot + 1);
}

Status QueueWorkerParams::validate() const {
  if (Status s = jobs.validate(); !s) return s;
  if (jobs.durable.empty()) return Error{"queue: the workers' consumer (durable) is empty", ErrorCode::InvalidArgument};
  if (results_stream.empty() || results_stream.find_first_of(" .*>") != std::string::npos)
    return Error{"queue: results_stream must be a name without spaces, '.', '*' or '>'", ErrorCode::InvalidArgument};
  if (concurrency < 1 || concurrency > 64)
    return Error{"queue: concurrency must be 1..64 (got " + std::to_string(concurrency) + ")", ErrorCode::InvalidArgument};
  if (!(poll_s > 0) || !std::isfinite(poll_s)) return Error{"queue: poll_s must be > 0", ErrorCode::InvalidArgument};
  if (!(job_timeout_s > 0) || !std::isfinite(job_timeout_s))
    return Error{"queue: job_timeout_s must be > 0", ErrorCode::InvalidArgument};
  return {};
}

QueueWorker::QueueWorker(const QueueWorkerParams& params, ModelStore& store, Scheduler& scheduler,
                         MetricsRegistry& metrics)
    : params_(params), store_(store), scheduler_(scheduler) {
  if (params_.name.empty()) params_.name = default_name();
  done_ = &metrics.counter("hvs_worker_jobs_total", "queue jobs answered, by outcome", {{"outcome", "done"}});
  failed_ = &metrics.counter("hvs_worker_jobs_total", "queue jobs answered, by outcome", {{"outcome", "failed"}});
  redelivered_ = &metrics.counter("hvs_worker_jobs_redelivered_total",
                                  "queue jobs this worker got on a second or later delivery");
  abandoned_ = &metrics.counter("hvs_worker_jobs_max_deliver_total",
                                "queue jobs answered ABORTED on their last delivery (max_deliver) without running");
  seconds_ = &metrics.histogram("hvs_worker_processing_seconds", "time from a job's delivery to its acknowledgement");
  in_flight_gauge_ = &metrics.gauge("hvs_worker_in_flight", "queue jobs being worked on");
}

QueueWorker::~QueueWorker() {
  drain();
  join();
}

Result<std::unique_ptr<QueueWorker>> QueueWorker::start(const QueueWorkerParams& params, ModelStore& store,
                                                        Scheduler& scheduler, MetricsRegistry& metrics) {
  if (Status s = params.validate(); !s) return s.error();
  std::unique_ptr<QueueWorker> w(new QueueWorker(params, store, scheduler, metrics));
  queue::JobQueueParams rp = params.jobs;  // the results stream: same server and credentials, no consumer
  rp.stream = params.results_stream;
  rp.subjects = "hvs.results.>";
  rp.durable.clear();
  rp.filter_subject.clear();
  rp.source_domains.clear();
  auto results = queue::JobQueue::open(rp);
  if (!results) return results.error();
  w->results_ = std::move(*results);
  for (int i = 0; i < params.concurrency; ++i) {
    auto q = queue::JobQueue::open(params.jobs);
    if (!q) return q.error();
    w->connections_.push_back(std::move(*q));
  }
  for (auto& q : w->connections_) w->threads_.emplace_back([w = w.get(), q = q.get()] { w->run(*q); });
  return w;
}

void QueueWorker::drain() { draining_ = true; }

void QueueWorker::join() {
  for (std::thread& t : threads_)
    if (t.joinable()) t.join();
}

void QueueWorker::run(queue::JobQueue& jobs) {
  double backoff_s = 0.1;
  std::string last_error;
  while (!draining_) {
    auto got = jobs.fetch(1, params_.poll_s);
    if (!got) {  // the server is away (the library reconnects) or refuses: say it once, retry
      if (got.message() != last_error) {
        std::fprintf(stderr, "hvs worker: %s; retrying\n", got.message().c_str());
        last_error = got.message();
      }
      std::this_thread::sleep_for(Seconds(backoff_s));
      backoff_s = std::min(2.0, backoff_s * 2);
      continue;
    }
    backoff_s = 0.1;
    last_error.clear();
    for (queue::Job& job : *got) handle(job, jobs);
  }
}

void QueueWorker::handle(queue::Job& job, const queue::JobQueue& jobs) {
  const auto t0 = Clock::now();
  ++in_flight_;
  in_flight_gauge_->inc();
  if (job.delivered() > 1) redelivered_->inc();
  const std::string site = site_of_subject(job.subject());
  if (!valid_site_name(site)) {  // no results subject to answer on: dropped, so that it is not redelivered
    std::fprintf(stderr, "hvs worker: a job on %s names no site; dropped\n", job.subject().c_str());
    (void)job.ack();
    failed_->inc();
    in_flight_gauge_->dec();
    --in_flight_;
    return;
  }
  v1::QueueResult res;
  answer(job, site, jobs, res);
  res.set_site(site);
  res.set_worker(params_.name);
  res.set_deliveries(static_cast<uint32_t>(job.delivered()));
  res.set_seconds(since(t0));
  if (res.job_id().empty()) res.set_job_id(job.msg_id());  // not a QueueJob: answered under its message id
  const std::string id = res.job_id();
  std::string bytes;
  res.SerializeToString(&bytes);
  if (Status st = publish_result(site, id, bytes); st) {
    if (Status a = job.ack(); !a) std::fprintf(stderr, "hvs worker: %s\n", a.message().c_str());
    (res.error_code() ? failed_ : done_)->inc();
    seconds_->observe(since(t0));
    if (res.error_code())
      std::fprintf(stderr, "hvs worker: job %s: error %d: %s\n", id.c_str(), res.error_code(),
                   res.error_message().c_str());
  } else {  // not acknowledged: it is delivered again after the ack wait
    std::fprintf(stderr, "hvs worker: job %s: the result could not be published (%s); left for redelivery\n",
                 id.c_str(), st.message().c_str());
  }
  in_flight_gauge_->dec();
  --in_flight_;
}

void QueueWorker::answer(queue::Job& job, const std::string& site, const queue::JobQueue& jobs, v1::QueueResult& out) {
  auto fail = [&](grpc::StatusCode code, const std::string& message) {
    out.clear_response();
    out.set_error_code(code);
    out.set_error_message(message);
  };
  v1::QueueJob qj;
  if (!qj.ParseFromString(job.data()))
    return fail(grpc::INVALID_ARGUMENT, "the job (" + std::to_string(job.data().size()) +
                                            " bytes) is not an hvs.v1.QueueJob");
  out.set_job_id(qj.job_id().empty() ? job.msg_id() : qj.job_id());
  out.set_scene_id(qj.scene_id());
  out.set_im_id(qj.im_id());
  if (!qj.site().empty() && qj.site() != site)
    return fail(grpc::PERMISSION_DENIED, "the job names site " + qj.site() + " but was published on " + job.subject());
  const int max_deliver = jobs.max_deliver();  // the consumer's, which may predate this worker
  if (max_deliver > 1 && job.delivered() >= static_cast<uint64_t>(max_deliver)) {
    abandoned_->inc();
    return fail(grpc::ABORTED, "delivered " + std::to_string(job.delivered()) +
                                   " times without an answer (max_deliver): every worker that took it stopped or "
                                   "ran past the ack wait; it is not run again");
  }
  if (qj.work_case() == v1::QueueJob::WORK_NOT_SET)
    return fail(grpc::INVALID_ARGUMENT, "the job has neither verify nor recognize");

  Job sj;  // the scheduler's job
  std::optional<VerifyInput> vin;
  std::shared_ptr<const RecognizeWireInput> rin;
  auto set = store_.current();
  if (qj.has_verify()) {
    auto in = verify_input_of(qj.verify(), params_.limits);
    if (!in) return fail(to_grpc(in.problem().code), "verify." + in.problem().text());
    for (const WireHypothesis& h : in->hypotheses)
      if (!set->find(h.hypothesis.model_id))
        return fail(grpc::NOT_FOUND, "verify." + h.field + ".hypothesis.class_id: unknown model " +
                                         class_id_of(h.hypothesis.model_id) + " (this worker's --models lacks it)");
    vin = *in;
    sj.input = std::move(*in);
  } else {
    auto in = recognize_input_of(qj.recognize(), params_.limits);
    if (!in) return fail(to_grpc(in.problem().code), "recognize." + in.problem().text());
    for (int id : in->model_ids)
      if (!set->find(id))
        return fail(grpc::NOT_FOUND, "recognize.options.class_ids: unknown model " + class_id_of(id));
    if (in->world_model_id >= 0 && !set->find(in->world_model_id))
      return fail(grpc::NOT_FOUND, "recognize.world_class_id: unknown model " + class_id_of(in->world_model_id));
    rin = std::make_shared<const RecognizeWireInput>(std::move(*in));
    sj.recognize = rin;
  }
  sj.deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(Seconds(params_.job_timeout_s));
  std::future<JobOutcome> f = scheduler_.submit(std::move(sj));
  // Long work renews the ack wait, so the job is not given to another worker while this one is on it.
  const double renew_s = std::max(0.2, params_.jobs.ack_wait_s / 3);
  while (f.wait_for(Seconds(renew_s)) != std::future_status::ready) (void)job.in_progress();
  JobOutcome o = f.get();
  if (o.code != JobCode::Ok) return fail(to_grpc(o.code), o.message);
  if (vin) fill_verify_response(*vin, o.output, out.mutable_verify());
  else fill_recognize_response(*rin, o.output, out.mutable_recognize());
}

Status QueueWorker::publish_result(const std::string& site, const std::string& id, const std::string& bytes) {
  const std::string subject = "hvs.results." + site;
  Status last;
  for (int attempt = 0; attempt < 30; ++attempt) {  // about a minute while the server restarts
    if (attempt) std::this_thread::sleep_for(Seconds(std::min(2.0, 0.1 * (1 << std::min(attempt, 5)))));
    std::lock_guard lock(results_mutex_);
    if (!sites_with_consumer_.count(site)) {
      last = results_->ensure_consumer(site, subject);
      if (!last) continue;
      sites_with_consumer_.insert(site);
    }
    auto p = results_->publish(subject, bytes, id);
    if (p) return {};
    last = p.error();
    if (p.error().code == ErrorCode::InvalidArgument || p.error().code == ErrorCode::ResourceExhausted) break;
  }
  return last;
}

}  // namespace hvs::server
