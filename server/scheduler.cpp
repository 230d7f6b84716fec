#include "server/scheduler.hpp"

#include <algorithm>
#include <cstring>

#include "pipeline/engine.hpp"

namespace hvs::server {

const char* job_code_name(JobCode c) {
  switch (c) {
    case JobCode::Ok: return "OK";
    case JobCode::InvalidArgument: return "INVALID_ARGUMENT";
    case JobCode::NotFound: return "NOT_FOUND";
    case JobCode::ResourceExhausted: return "RESOURCE_EXHAUSTED";
    case JobCode::Unavailable: return "UNAVAILABLE";
    case JobCode::DeadlineExceeded: return "DEADLINE_EXCEEDED";
    case JobCode::Cancelled: return "CANCELLED";
    case JobCode::Internal: return "INTERNAL";
  }
  return "UNKNOWN";
}

JobCode job_code_of(ErrorCode c, bool device_lost) {
  if (device_lost) return JobCode::Unavailable;  // the device is gone: retry on another server
  switch (c) {
    case ErrorCode::InvalidArgument: return JobCode::InvalidArgument;
    case ErrorCode::NotFound: return JobCode::NotFound;
    case ErrorCode::ResourceExhausted: return JobCode::ResourceExhausted;
    case ErrorCode::DeviceLost: return JobCode::Unavailable;
    case ErrorCode::Io:
    case ErrorCode::Internal: return JobCode::Internal;
  }
  return JobCode::Internal;
}

uint64_t frame_hash(const Frame& f) {
  uint64_t h = 1469598103934665603ull;  // FNV-1a, 8 bytes at a time
  auto mix = [&h](const void* p, size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
      uint64_t w;
      std::memcpy(&w, b + i, 8);
      h = (h ^ w) * 1099511628211ull;
    }
    for (; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  };
  const double k[4] = {f.camera.fx, f.camera.fy, f.camera.cx, f.camera.cy};
  const int wh[2] = {f.camera.width, f.camera.height};
  mix(k, sizeof k);
  mix(wh, sizeof wh);
  mix(f.depth.data.data(), f.depth.data.size() * sizeof(float));
  mix(f.color.data.data(), f.color.data.size() * sizeof(Rgb8));
  return h;
}

struct Scheduler::EngineState {
  std::shared_ptr<const ModelSet> models;
  pipeline::Engine engine;
  /// The generators' form of the models that recognition has looked for so far (built on first use: a server that
  /// only verifies never pays for it). Points into `models`.
  std::map<int, pipeline::MatchModel> match;
};

namespace {

bool mergeable(const VerifyInput& in) { return in.options.search == "none"; }

bool same_batch(const Job& a, uint64_t ha, const Job& b, uint64_t hb) {
  return mergeable(a.input) && mergeable(b.input) && ha == hb &&
         a.input.options.pixel_stride == b.input.options.pixel_stride &&
         a.input.options.cascade == b.input.options.cascade &&
         a.input.frame.camera.width == b.input.frame.camera.width &&
         a.input.frame.camera.height == b.input.frame.camera.height && a.input.frame.depth.data == b.input.frame.depth.data &&
         a.input.frame.color.data == b.input.frame.color.data;
}


}  // namespace

Result<std::unique_ptr<Scheduler>> Scheduler::start(const SchedulerParams& params, ModelStore& store,
                                                    std::function<void(int, int, double)> on_batch) {
  if (params.queue_capacity < 1) return Error{"queue capacity must be >= 1"};
  if (!(params.batch_wait_s >= 0 && params.batch_wait_s <= 1)) return Error{"batch wait must be in [0, 1] s"};
  auto s = std::unique_ptr<Scheduler>(new Scheduler);
  s->params_ = params;
  s->store_ = &store;
  s->on_batch_ = std::move(on_batch);
  if (Status st = s->ensure_engine(); !st) return st.error();
  s->worker_ = std::thread([p = s.get()] { p->run(); });
  return s;
}

Scheduler::~Scheduler() {
  drain();
  if (worker_.joinable()) worker_.join();
}

Status Scheduler::ensure_engine() {
  auto models = store_->current();
  if (engine_ && engine_->models == models) return {};
  const VerifyParams& vp = params_.settings.verify;  // the evidence tolerances are the engine's
  auto e = pipeline::make_engine(params_.backend, params_.device, models->library, vp);
  if (!e) return e.error();
  auto state = std::make_unique<EngineState>();
  state->models = std::move(models);
  state->engine = std::move(*e);
  engine_ = std::move(state);  // the old engine (and its set) go only now
  device_name_ = engine_->engine.device;
  return {};
}

std::future<JobOutcome> Scheduler::submit(Job job) {
  auto p = std::make_unique<Pending>();
  std::future<JobOutcome> f = p->promise.get_future();
  if (draining_) {
    p->promise.set_value({JobCode::Unavailable, "the server is draining; retry on another server", {}});
    return f;
  }
  if (device_lost_) {
    p->promise.set_value({JobCode::Unavailable, "the Vulkan device was lost; retry on another server", {}});
    return f;
  }
  p->frame_hash = mergeable(job.input) ? frame_hash(job.input.frame) : 0;
  p->enqueued = Clock::now();
  p->job = std::move(job);
  {
    std::lock_guard lock(mutex_);
    if (static_cast<int>(queue_.size()) >= params_.queue_capacity) {
      p->promise.set_value({JobCode::ResourceExhausted,
                            "the verification queue is full (" + std::to_string(params_.queue_capacity) +
                                " requests waiting); retry later",
                            {}});
      return f;
    }
    queue_.push_back(std::move(p));
  }
  cv_.notify_one();
  return f;
}

std::future<Status> Scheduler::post(std::function<Status(pipeline::Engine&, const ModelSet&)> task) {
  auto t = std::make_unique<Task>();
  t->fn = std::move(task);
  std::future<Status> f = t->done.get_future();
  {
    std::lock_guard lock(mutex_);
    if (stop_) {
      t->done.set_value(Error{"the server is draining"});
      return f;
    }
    tasks_.push_back(std::move(t));
  }
  cv_.notify_one();
  return f;
}

void Scheduler::drain() {
  draining_ = true;
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
}

size_t Scheduler::queue_depth() const {
  std::lock_guard lock(mutex_);
  return queue_.size();
}

void Scheduler::run() {
  for (;;) {
    std::vector<std::unique_ptr<Pending>> batch;
    std::unique_ptr<Task> task;
    {
      std::unique_lock lock(mutex_);
      cv_.wait(lock, [&] { return stop_ || !queue_.empty() || !tasks_.empty(); });
      if (!tasks_.empty()) {
        task = std::move(tasks_.front());
        tasks_.pop_front();
      }
    }
    if (task) {
      Status st = ensure_engine();
      if (st) st = task->fn(engine_->engine, *engine_->models);
      task->done.set_value(std::move(st));
      continue;
    }
    {
      std::unique_lock lock(mutex_);
      if (queue_.empty()) {
        if (stop_ && tasks_.empty()) return;  // stopping and nothing left
        continue;
      }
      batch.push_back(std::move(queue_.front()));
      queue_.pop_front();
      Pending& first = *batch.front();
      if (mergeable(first.job.input)) {
        // Gather every queued job on the same frame; wait (bounded) for more to arrive.
        const auto until = first.enqueued + std::chrono::duration_cast<Clock::duration>(
                                                std::chrono::duration<double>(params_.batch_wait_s));
        size_t hyps = first.job.input.hypotheses.size();
        auto gather = [&] {
          for (auto it = queue_.begin(); it != queue_.end();) {
            if (same_batch(first.job, first.frame_hash, (*it)->job, (*it)->frame_hash) &&
                hyps + (*it)->job.input.hypotheses.size() <= static_cast<size_t>(params_.max_batch_hypotheses)) {
              hyps += (*it)->job.input.hypotheses.size();
              batch.push_back(std::move(*it));
              it = queue_.erase(it);
            } else {
              ++it;
            }
          }
        };
        gather();
        while (!stop_ && Clock::now() < until && hyps < static_cast<size_t>(params_.max_batch_hypotheses)) {
          cv_.wait_until(lock, until);
          gather();
        }
      }
    }
    run_batch(batch);
  }
}

void Scheduler::run_batch(std::vector<std::unique_ptr<Pending>>& batch) {
  const auto t0 = Clock::now();
  // Jobs whose caller is gone or out of time are not run.
  std::vector<std::unique_ptr<Pending>> live;
  for (auto& p : batch) {
    if (p->job.cancelled && p->job.cancelled()) {
      p->promise.set_value({JobCode::Cancelled, "the call was cancelled before it reached the device", {}});
      ++stats_.jobs_expired;
    } else if (t0 >= p->job.deadline) {
      p->promise.set_value({JobCode::DeadlineExceeded, "the deadline passed while the request was queued", {}});
      ++stats_.jobs_expired;
    } else {
      live.push_back(std::move(p));
    }
  }
  if (live.empty()) return;
  auto fail_all = [&](JobCode code, const std::string& msg) {
    for (auto& p : live) p->promise.set_value({code, msg, {}});
  };
  if (Status st = ensure_engine(); !st) {
    if (st.error().code == ErrorCode::DeviceLost) device_lost_ = true;
    fail_all(JobCode::Unavailable, "the device engine could not be rebuilt: " + st.message());
    return;
  }
  const ModelSet& models = *engine_->models;
  // Unknown models (e.g. a set that changed after the service checked) fail their own job only.
  for (auto it = live.begin(); it != live.end();) {
    std::string missing;
    for (const WireHypothesis& h : (*it)->job.input.hypotheses)
      if (!models.find(h.hypothesis.model_id)) {
        missing = h.field + ".hypothesis.class_id: unknown model " + class_id_of(h.hypothesis.model_id);
        break;
      }
    if (!missing.empty()) {
      (*it)->promise.set_value({JobCode::NotFound, missing, {}});
      it = live.erase(it);
    } else {
      ++it;
    }
  }
  if (live.empty()) return;

  if (live.front()->job.recognize) return run_recognition(*live.front(), t0);  // alone: never merged

  EvidenceBackend& backend = *engine_->engine.backend;
  const VerifyInput& first = live.front()->job.input;
  VerifyParams vp = params_.settings.verify;
  vp.pixel_stride = first.options.pixel_stride;
  if (!first.options.cascade.empty()) vp.cascade.enabled = first.options.cascade == "on";
  int total_hyps = 0;
  for (auto& p : live) total_hyps += static_cast<int>(p->job.input.hypotheses.size());

  auto finish = [&](Pending& p, JobOutput out, double verify_s) {
    out.models = engine_->models;
    out.queue_s = std::chrono::duration<double>(t0 - p.enqueued).count();
    out.verify_s = verify_s;
    out.batch_requests = static_cast<int>(live.size());
    out.batch_hypotheses = total_hyps;
    out.device = device_name_;
    p.promise.set_value({JobCode::Ok, "", std::move(out)});
    ++stats_.jobs_done;
  };
  auto on_error = [&](const Error& e) {
    if (e.code == ErrorCode::DeviceLost) device_lost_ = true;
    fail_all(job_code_of(e.code, device_lost_), e.message);
  };

  if (!mergeable(first)) {  // a scene search: one request
    SceneParams sp = params_.settings.scene;
    if (first.options.clutter_weight > 0) sp.clutter_weight = first.options.clutter_weight;
    if (first.options.support != "none" && !first.options.support.empty()) {
      sp.support.reset();
      sp.estimate_support = false;
      if (Status st = parse_support(first.options.support, sp); !st)
        return fail_all(JobCode::InvalidArgument, "options.support: " + st.message());
    }
    SearchParams search = params_.settings.search;
    auto m = parse_search(first.options.search == "ga" ? "ga" : first.options.search);
    if (!m) return fail_all(JobCode::InvalidArgument, "options.search: " + m.message());
    search.method = *m;
    if (*m == SearchMethod::Greedy || *m == SearchMethod::Genetic) search.fallback = *m;
    std::vector<Hypothesis> hyps;
    for (const WireHypothesis& h : first.hypotheses) hyps.push_back(h.hypothesis);
    auto sv = verify_scene(backend, models.library, first.frame, hyps, vp, sp, search);
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    if (!sv) return on_error(sv.error());
    JobOutput out;
    out.results = sv->results;
    out.scene = std::move(*sv);
    finish(*live.front(), std::move(out), dt);
    ++stats_.batches;
    if (on_batch_) on_batch_(1, total_hyps, dt);
    return;
  }

  // Independent verdicts for every merged request in one device batch, split back per request.
  std::vector<Hypothesis> all;
  std::vector<size_t> offset;
  for (auto& p : live) {
    offset.push_back(all.size());
    for (const WireHypothesis& h : p->job.input.hypotheses) all.push_back(h.hypothesis);
  }
  auto results = verify_hypotheses(backend, first.frame, all, vp);
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  if (!results) return on_error(results.error());
  std::vector<std::vector<HypothesisResult>> per(live.size());
  for (HypothesisResult& r : *results) {  // ranked order is kept within each request
    const size_t j = std::upper_bound(offset.begin(), offset.end(), static_cast<size_t>(r.index)) - offset.begin() - 1;
    r.index -= static_cast<int>(offset[j]);
    per[j].push_back(std::move(r));
  }
  for (size_t j = 0; j < live.size(); ++j) {
    JobOutput out;
    out.results = std::move(per[j]);
    finish(*live[j], std::move(out), dt);
  }
  ++stats_.batches;
  if (live.size() > 1) stats_.merged_requests += live.size();
  if (on_batch_) on_batch_(static_cast<int>(live.size()), total_hyps, dt);
}

void Scheduler::run_recognition(Pending& p, Clock::time_point t0) {
  const RecognizeWireInput& in = *p.job.recognize;
  const ModelSet& models = *engine_->models;
  // The models to look for: those asked for, else every model of the set but the world.
  std::set<int> ids = in.model_ids;
  if (ids.empty())
    for (const auto& [id, m] : models.models)
      if (id != in.world_model_id) ids.insert(id);
  std::vector<const Model*> todo;
  for (int id : ids) {
    const StoredModel* m = models.find(id);
    if (!m) {
      p.promise.set_value({JobCode::NotFound, "options.class_ids: unknown model " + class_id_of(id), {}});
      return;
    }
    if (!engine_->match.count(id)) todo.push_back(&m->model);
  }
  if (in.world_model_id >= 0 && !models.find(in.world_model_id)) {
    p.promise.set_value({JobCode::NotFound, "world_class_id: unknown model " + class_id_of(in.world_model_id), {}});
    return;
  }
  if (!todo.empty()) {
    std::map<int, std::string> problems;
    auto made = pipeline::prepare_match_models(todo, params_.settings.recognize, &problems);
    for (auto& [id, m] : made) engine_->match.emplace(id, std::move(m));
    if (!problems.empty()) {
      p.promise.set_value({JobCode::InvalidArgument, "model " + class_id_of(problems.begin()->first) +
                                                         " cannot be used for recognition: " + problems.begin()->second,
                           {}});
      return;
    }
  }
  pipeline::RecognizeInput rin;
  rin.frame = &in.frame;
  rin.T_cam_world = in.T_cam_world;
  rin.before = in.before.get();
  rin.before_name = "before";
  rin.world_model_id = in.world_model_id;
  rin.world_name = "world_class_id " + class_id_of(in.world_model_id);
  rin.model_ids = ids;
  auto im = std::make_shared<pipeline::RecognizedImage>();
  Status st = pipeline::recognize_image(*im, rin, engine_->engine, models.library, engine_->match, params_.settings);
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  if (!st) {
    if (st.error().code == ErrorCode::DeviceLost) device_lost_ = true;
    p.promise.set_value({job_code_of(st.error().code, device_lost_), st.message(), {}});
    return;
  }
  const int n = static_cast<int>(im->results.size());
  JobOutput out;
  out.results = im->results;
  out.recognition = std::move(im);
  out.models = engine_->models;
  out.queue_s = std::chrono::duration<double>(t0 - p.enqueued).count();
  out.verify_s = dt;
  out.batch_hypotheses = n;
  out.device = device_name_;
  p.promise.set_value({JobCode::Ok, "", std::move(out)});
  ++stats_.jobs_done;
  ++stats_.batches;
  if (on_batch_) on_batch_(1, n, dt);
}

}  // namespace hvs::server
