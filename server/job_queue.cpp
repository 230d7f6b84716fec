#include "server/job_queue.hpp"

#include <nats/nats.h>

#include <cmath>
#include <mutex>
#include <utility>

namespace hvs::queue {
namespace {

int64_t to_ms(double s) { return static_cast<int64_t>(std::llround(s * 1e3)); }
int64_t to_ns(double s) { return static_cast<int64_t>(std::llround(s * 1e9)); }

/// "what: <library status text> (<its last error>)", ErrorCode by what failed.
Error nats_error(const std::string& what, natsStatus s, jsErrCode jerr = static_cast<jsErrCode>(0),
                 ErrorCode code = ErrorCode::Internal) {
  std::string text = what + ": " + natsStatus_GetText(s);
  natsStatus last = NATS_OK;
  const char* detail = nats_GetLastError(&last);
  if (detail && *detail) text += " (" + std::string(detail) + ")";
  if (jerr) text += " [JetStream error " + std::to_string(static_cast<int>(jerr)) + "]";
  if (s == NATS_NO_SERVER || s == NATS_CONNECTION_CLOSED || s == NATS_TIMEOUT) code = ErrorCode::Io;
  if (s == NATS_NOT_PERMITTED) code = ErrorCode::InvalidArgument;
  return Error{text, code};
}

}  // namespace

Status JobQueueParams::validate() const {
  auto bad = [](const std::string& m) { return Error{"queue: " + m, ErrorCode::InvalidArgument}; };
  if (url.empty()) return bad("url is empty");
  auto is_name = [](const std::string& s) { return !s.empty() && s.find_first_of(" .*>") == std::string::npos; };
  if (!is_name(stream))
    return bad("stream must be a name without spaces, '.', '*' or '>' (got \"" + stream + "\")");
  if (subjects.empty()) return bad("subjects is empty");
  if (!(is_name(durable) || (durable.empty() && role == Role::Worker)))
    return bad("durable must be a name without spaces, '.', '*' or '>' (got \"" + durable + "\")");
  if (!(ack_wait_s >= 0.1) || !std::isfinite(ack_wait_s)) return bad("ack_wait_s must be >= 0.1");
  if (max_deliver < 1) return bad("max_deliver must be >= 1 (got " + std::to_string(max_deliver) + ")");
  if (!(duplicate_window_s >= 1) || !std::isfinite(duplicate_window_s)) return bad("duplicate_window_s must be >= 1");
  if (max_bytes < (int64_t{1} << 20)) return bad("max_bytes must be >= 1 MiB");
  if (!domain.empty() && !is_name(domain)) return bad("domain must be a name without spaces, '.', '*' or '>'");
  for (const std::string& d : source_domains)
    if (!is_name(d)) return bad("source domain \"" + d + "\" must be a name without spaces, '.', '*' or '>'");
  if (!source_domains.empty() && !is_name(edge_stream)) return bad("edge_stream must be a stream name");
  if (!(timeout_s > 0) || !std::isfinite(timeout_s)) return bad("timeout_s must be > 0");
  return {};
}

// ---- Job ------------------------------------------------------------------------------------------------------

struct Job::Msg {
  natsMsg* msg = nullptr;
  jsOptions options;
  ~Msg() { natsMsg_Destroy(msg); }
};

Job::Job(std::unique_ptr<Msg> msg) : msg_(std::move(msg)) {
  natsMsg* m = msg_->msg;
  subject_ = natsMsg_GetSubject(m) ? natsMsg_GetSubject(m) : "";
  if (natsMsg_GetDataLength(m) > 0) data_.assign(natsMsg_GetData(m), static_cast<size_t>(natsMsg_GetDataLength(m)));
  const char* id = nullptr;
  if (natsMsgHeader_Get(m, "Nats-Msg-Id", &id) == NATS_OK && id) msg_id_ = id;
  jsMsgMetaData* meta = nullptr;
  if (natsMsg_GetMetaData(&meta, m) == NATS_OK && meta) delivered_ = meta->NumDelivered;
  jsMsgMetaData_Destroy(meta);
}
Job::Job(Job&&) noexcept = default;
Job& Job::operator=(Job&&) noexcept = default;
Job::~Job() = default;

Status Job::ack() {
  if (!msg_) return Error{"queue: the job was answered already"};
  jsErrCode jerr = static_cast<jsErrCode>(0);
  const natsStatus s = natsMsg_AckSync(msg_->msg, &msg_->options, &jerr);
  if (s != NATS_OK) return nats_error("queue: acknowledging " + subject_, s, jerr);
  msg_.reset();
  return {};
}

Status Job::nak() {
  if (!msg_) return Error{"queue: the job was answered already"};
  const natsStatus s = natsMsg_Nak(msg_->msg, &msg_->options);
  if (s != NATS_OK) return nats_error("queue: giving back " + subject_, s);
  msg_.reset();
  return {};
}

Status Job::in_progress() {
  if (!msg_) return Error{"queue: the job was answered already"};
  const natsStatus s = natsMsg_InProgress(msg_->msg, &msg_->options);
  if (s != NATS_OK) return nats_error("queue: extending " + subject_, s);
  return {};
}

// ---- JobQueue -------------------------------------------------------------------------------------------------

struct JobQueue::Impl {
  JobQueueParams params;
  std::mutex mutex;
  std::string refused;  // the last asynchronous permissions error of the server, "" for none
  natsConnection* connection = nullptr;
  jsCtx* js = nullptr;
  jsOptions options;
  natsSubscription* pull = nullptr;  // made by the first fetch: a publisher never subscribes
  int max_deliver = -1;              // the consumer's setting (an existing consumer's own, not the params')
  ~Impl() {
    natsSubscription_Destroy(pull);
    jsCtx_Destroy(js);
    natsConnection_Destroy(connection);
  }
};

namespace {

/// The server refuses a publish or a subscription it does not permit asynchronously (-ERR 'Permissions
/// Violation ...'): kept so that the call that waited in vain can say why.
void on_async_error(natsConnection* nc, natsSubscription*, natsStatus err, void* closure) {
  if (err != NATS_NOT_PERMITTED) return;
  auto* impl = static_cast<JobQueue::Impl*>(closure);
  const char* text = nullptr;
  natsConnection_GetLastError(nc, &text);
  std::lock_guard<std::mutex> lock(impl->mutex);
  impl->refused = text && *text ? text : "not permitted";
}

/// The durable consumer `durable` of the stream, made when missing (an existing one is kept as it is).
Status make_consumer(JobQueue::Impl& impl, const std::string& durable, const std::string& filter, int max_deliver,
                     int* actual_max_deliver = nullptr) {
  const JobQueueParams& p = impl.params;
  jsErrCode jerr = static_cast<jsErrCode>(0);
  jsConsumerInfo* ci = nullptr;
  natsStatus s = js_GetConsumerInfo(&ci, impl.js, p.stream.c_str(), durable.c_str(), nullptr, &jerr);
  if (actual_max_deliver) *actual_max_deliver = s == NATS_OK && ci->Config ? static_cast<int>(ci->Config->MaxDeliver) : max_deliver;
  jsConsumerInfo_Destroy(ci);
  if (s == NATS_NOT_FOUND) {
    jsConsumerConfig cc;
    jsConsumerConfig_Init(&cc);
    cc.Durable = durable.c_str();
    cc.AckPolicy = js_AckExplicit;
    cc.AckWait = to_ns(p.ack_wait_s);
    cc.MaxDeliver = max_deliver;
    cc.FilterSubject = filter.empty() ? nullptr : filter.c_str();
    ci = nullptr;
    s = js_AddConsumer(&ci, impl.js, p.stream.c_str(), &cc, nullptr, &jerr);
    jsConsumerInfo_Destroy(ci);
    if (s != NATS_OK) {  // another worker may have made it meanwhile
      ci = nullptr;
      if (js_GetConsumerInfo(&ci, impl.js, p.stream.c_str(), durable.c_str(), nullptr, nullptr) == NATS_OK) s = NATS_OK;
      jsConsumerInfo_Destroy(ci);
    }
  }
  if (s != NATS_OK) return nats_error("queue: consumer " + durable + " of " + p.stream, s, jerr);
  return {};
}

}  // namespace

JobQueue::JobQueue(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
JobQueue::~JobQueue() = default;

Result<std::unique_ptr<JobQueue>> JobQueue::open(const JobQueueParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  auto impl = std::make_unique<Impl>();
  impl->params = p;
  natsOptions* opts = nullptr;
  natsStatus s = natsOptions_Create(&opts);
  if (s == NATS_OK) s = natsOptions_SetURL(opts, p.url.c_str());
  if (s == NATS_OK) s = natsOptions_SetTimeout(opts, to_ms(p.timeout_s));
  if (s == NATS_OK && !p.user.empty()) s = natsOptions_SetUserInfo(opts, p.user.c_str(), p.password.c_str());
  if (s == NATS_OK && !p.token.empty()) s = natsOptions_SetToken(opts, p.token.c_str());
  if (s == NATS_OK) s = natsOptions_SetErrorHandler(opts, on_async_error, impl.get());
  if (s == NATS_OK && !p.creds_file.empty()) s = natsOptions_SetUserCredentialsFromFiles(opts, p.creds_file.c_str(), nullptr);
  if (s == NATS_OK && !p.tls_ca.empty()) s = natsOptions_SetSecure(opts, true);
  if (s == NATS_OK && !p.tls_ca.empty()) s = natsOptions_LoadCATrustedCertificates(opts, p.tls_ca.c_str());
  if (s == NATS_OK && !p.inbox_prefix.empty()) s = natsOptions_SetCustomInboxPrefix(opts, p.inbox_prefix.c_str());
  if (s == NATS_OK) s = natsOptions_SetMaxReconnect(opts, -1);  // a worker outlives a restart of the server
  if (s == NATS_OK) s = natsConnection_Connect(&impl->connection, opts);
  natsOptions_Destroy(opts);
  if (s != NATS_OK) return nats_error("queue: connecting to " + p.url, s, static_cast<jsErrCode>(0), ErrorCode::Io);
  jsOptions_Init(&impl->options);
  impl->options.Wait = to_ms(p.timeout_s);
  if (!p.domain.empty()) impl->options.Domain = impl->params.domain.c_str();
  if ((s = natsConnection_JetStream(&impl->js, impl->connection, &impl->options)) != NATS_OK)
    return nats_error("queue: JetStream on " + p.url, s);
  if (p.role == Role::Site) return std::unique_ptr<JobQueue>(new JobQueue(std::move(impl)));
  // The stream: kept as it is when it exists (its settings are the operator's then), else created.
  jsErrCode jerr = static_cast<jsErrCode>(0);
  jsStreamInfo* si = nullptr;  // kept: an existing stream's sources are compared below
  s = js_GetStreamInfo(&si, impl->js, p.stream.c_str(), nullptr, &jerr);
  // The edge sites' streams this one sources (source_domains).
  std::vector<jsExternalStream> externals(p.source_domains.size());
  std::vector<jsStreamSource> sources(p.source_domains.size());
  std::vector<std::string> prefixes(p.source_domains.size());
  std::vector<jsStreamSource*> source_list;
  for (size_t i = 0; i < p.source_domains.size(); ++i) {
    prefixes[i] = "$JS." + p.source_domains[i] + ".API";
    jsExternalStream_Init(&externals[i]);
    externals[i].APIPrefix = prefixes[i].c_str();
    externals[i].DeliverPrefix = "";  // same account: the deliveries need no prefix (the library wants a string)
    jsStreamSource_Init(&sources[i]);
    sources[i].Name = p.edge_stream.c_str();
    sources[i].External = &externals[i];
    source_list.push_back(&sources[i]);
  }
  if (s == NATS_NOT_FOUND) {
    jsStreamConfig cfg;
    jsStreamConfig_Init(&cfg);
    const char* subjects[] = {p.subjects.c_str()};
    cfg.Name = p.stream.c_str();
    cfg.Subjects = subjects;
    cfg.SubjectsLen = 1;
    // Work-queue: a job is deleted when acknowledged. Limits (an edge stream): kept for the duplicate window.
    cfg.Retention = p.work_queue ? js_WorkQueuePolicy : js_LimitsPolicy;
    if (!p.work_queue) cfg.MaxAge = to_ns(p.duplicate_window_s);
    cfg.Storage = js_FileStorage;  // and survives a restart of the server
    cfg.Duplicates = to_ns(p.duplicate_window_s);
    cfg.MaxBytes = p.max_bytes;
    cfg.Sources = source_list.empty() ? nullptr : source_list.data();
    cfg.SourcesLen = static_cast<int>(source_list.size());
    jsStreamInfo* made = nullptr;
    s = js_AddStream(&made, impl->js, &cfg, nullptr, &jerr);
    jsStreamInfo_Destroy(made);
  } else if (s == NATS_OK && !source_list.empty()) {  // an existing stream: add the edge sources it lacks
    std::vector<jsStreamSource*> all(si->Config->Sources, si->Config->Sources + si->Config->SourcesLen);
    bool added = false;
    for (jsStreamSource* want : source_list) {
      bool have = false;
      for (jsStreamSource* got : all)
        have |= got->Name && got->External && got->External->APIPrefix &&
                std::string(got->Name) == want->Name && std::string(got->External->APIPrefix) == want->External->APIPrefix;
      if (!have) all.push_back(want), added = true;
    }
    if (added) {
      jsStreamConfig cfg = *si->Config;
      cfg.Sources = all.data();
      cfg.SourcesLen = static_cast<int>(all.size());
      jsStreamInfo* updated = nullptr;
      s = js_UpdateStream(&updated, impl->js, &cfg, nullptr, &jerr);
      jsStreamInfo_Destroy(updated);
    }
  }
  jsStreamInfo_Destroy(si);
  if (s != NATS_OK) return nats_error("queue: stream " + p.stream, s, jerr);
  if (!p.durable.empty()) {
    if (Status st = make_consumer(*impl, p.durable, p.filter_subject, p.max_deliver, &impl->max_deliver); !st)
      return st.error();
  }
  return std::unique_ptr<JobQueue>(new JobQueue(std::move(impl)));
}

Result<Published> JobQueue::publish(const std::string& subject, const std::string& data, const std::string& msg_id) {
  if (subject.empty()) return Error{"queue: the job subject is empty", ErrorCode::InvalidArgument};
  const int64_t limit = max_payload();
  if (limit > 0 && static_cast<int64_t>(data.size()) + 512 > limit)  // 512: the message id header and framing
    return Error{"queue: publishing " + subject + ": the message is " + std::to_string(data.size()) +
                     " bytes but the server takes at most " + std::to_string(limit) +
                     " (its max_payload; deploy/nats/hub.conf sets 32 MB)",
                 ErrorCode::ResourceExhausted};
  jsPubOptions po;
  jsPubOptions_Init(&po);
  po.MsgId = msg_id.empty() ? nullptr : msg_id.c_str();
  jsPubAck* ack = nullptr;
  jsErrCode jerr = static_cast<jsErrCode>(0);
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    impl_->refused.clear();
  }
  const natsStatus s =
      js_Publish(&ack, impl_->js, subject.c_str(), data.data(), static_cast<int>(data.size()), &po, &jerr);
  if (s != NATS_OK) {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    if (!impl_->refused.empty())
      return Error{"queue: publishing " + subject + ": permission denied: " + impl_->refused, ErrorCode::InvalidArgument};
    if (s == NATS_NO_RESPONDERS)
      return Error{"queue: publishing " + subject + ": no JetStream stream takes " + subject +
                       " (the first `hvs worker` makes the streams)",
                   ErrorCode::NotFound};
    return nats_error("queue: publishing " + subject, s, jerr);
  }
  Published out{ack->Sequence, ack->Duplicate};
  jsPubAck_Destroy(ack);
  return out;
}

Result<std::vector<Job>> JobQueue::fetch(int max, double timeout_s) {
  if (max < 1) return Error{"queue: fetch at least one job", ErrorCode::InvalidArgument};
  jsErrCode jerr = static_cast<jsErrCode>(0);
  natsStatus s = NATS_OK;
  if (impl_->params.durable.empty())
    return Error{"queue: this connection has no consumer to fetch from", ErrorCode::InvalidArgument};
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    impl_->refused.clear();
  }
  auto refused = [&]() -> std::string {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->refused;
  };
  if (!impl_->pull) {
    const std::string& subject =
        impl_->params.filter_subject.empty() ? impl_->params.subjects : impl_->params.filter_subject;
    jsSubOptions so;
    jsSubOptions_Init(&so);
    so.Stream = impl_->params.stream.c_str();
    so.Consumer = impl_->params.durable.c_str();  // bound to the durable consumer open() made
    s = js_PullSubscribe(&impl_->pull, impl_->js, subject.c_str(), impl_->params.durable.c_str(), &impl_->options,
                         &so, &jerr);
    const std::string what = "queue: pulling from " + impl_->params.stream + " consumer " + impl_->params.durable;
    if (s != NATS_OK && !refused().empty())
      return Error{what + ": permission denied: " + refused(), ErrorCode::InvalidArgument};
    if (s == NATS_NOT_FOUND) return Error{what + ": there is no such consumer yet", ErrorCode::NotFound};
    if (s != NATS_OK) return nats_error(what, s, jerr);
  }
  natsMsgList list{};
  s = natsSubscription_Fetch(&list, impl_->pull, max, to_ms(timeout_s), &jerr);
  std::vector<Job> jobs;
  if (s != NATS_OK && !refused().empty())  // a refused request times out, with the refusal on the side
    return Error{"queue: fetching from " + impl_->params.stream + ": permission denied: " + refused(),
                 ErrorCode::InvalidArgument};
  if (s == NATS_TIMEOUT) return jobs;  // nothing waiting
  if (s != NATS_OK) return nats_error("queue: fetching from " + impl_->params.stream, s, jerr);
  for (int i = 0; i < list.Count; ++i) {
    auto m = std::make_unique<Job::Msg>();
    m->msg = list.Msgs[i];
    m->options = impl_->options;
    list.Msgs[i] = nullptr;  // the job owns it now
    jobs.push_back(Job(std::move(m)));
  }
  natsMsgList_Destroy(&list);
  return jobs;
}

Result<uint64_t> JobQueue::pending() {
  jsStreamInfo* si = nullptr;
  jsErrCode jerr = static_cast<jsErrCode>(0);
  const natsStatus s = js_GetStreamInfo(&si, impl_->js, impl_->params.stream.c_str(), nullptr, &jerr);
  if (s != NATS_OK) return nats_error("queue: stream " + impl_->params.stream, s, jerr);
  const uint64_t n = si->State.Msgs;
  jsStreamInfo_Destroy(si);
  return n;
}

Status JobQueue::ensure_consumer(const std::string& durable, const std::string& filter_subject) {
  if (durable.empty() || durable.find_first_of(" .*>") != std::string::npos)
    return Error{"queue: a consumer name without spaces, '.', '*' or '>' (got \"" + durable + "\")",
                 ErrorCode::InvalidArgument};
  return make_consumer(*impl_, durable, filter_subject, -1);
}

int JobQueue::max_deliver() const { return impl_->max_deliver; }

int64_t JobQueue::max_payload() const { return natsConnection_GetMaxPayload(impl_->connection); }

}  // namespace hvs::queue
