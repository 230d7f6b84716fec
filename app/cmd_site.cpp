// `hvs site`: a capture site's batch through the durable work queue (deploy/nats/README.md). Every image of a
// BOP dataset (with its hypotheses from --hypotheses: verify; without: recognize, with the scene's before frame)
// is published as an hvs.v1.QueueJob on hvs.jobs.<site> with a de-duplicating message id (site, scene, image,
// content hash); then the results are pulled from the site's consumer of hvs.results.<site> until every job has
// one, and written as the CSV (and report) that `hvs verify` / `hvs recognize` write.
//
// Nothing is lost and nothing is done twice across crashes: a result is written to the journal folder (one file
// per job, written and synced before the result is acknowledged) and a job whose result is in the journal is not
// published again; a job published before is stored once by the stream (its message id). A run that times out
// waiting exits 3 and the next run collects what came meanwhile.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "app/command_util.hpp"
#include "app/dataset_requests.hpp"
#include "app/progress.hpp"
#include "core/loader_util.hpp"
#include "pipeline/dataset_models.hpp"
#include "server/job_queue.hpp"
#include "server/model_store.hpp"
#include "server/queue_worker.hpp"

namespace fs = std::filesystem;

namespace hvs::app {

namespace {

using Clock = std::chrono::steady_clock;

struct SiteJob {
  int scene_id = 0, im_id = 0;
  std::string id;     ///< the message id: site/scene/image/content hash
  std::string bytes;  ///< the serialized QueueJob
};

/// Writes `bytes` to `path` so that it is complete or absent after a crash (temporary file, fsync, rename).
Status write_durably(const fs::path& path, const std::string& bytes) {
  const std::string tmp = path.string() + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Error{tmp + ": cannot be written", ErrorCode::Io};
  size_t off = 0;
  while (off < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
    if (n <= 0) return ::close(fd), Error{tmp + ": write failed", ErrorCode::Io};
    off += static_cast<size_t>(n);
  }
  const bool synced = ::fsync(fd) == 0;
  ::close(fd);
  if (!synced || std::rename(tmp.c_str(), path.c_str()) != 0) return Error{path.string() + ": cannot be stored", ErrorCode::Io};
  return {};
}

std::string journal_file_of(const std::string& job_id) {
  std::string f = job_id;  // site/scene/image/hash -> site_scene_image_hash.result
  for (char& c : f)
    if (c == '/') c = '_';
  return f + ".result";
}

/// The jobs of this run: every image with its request, in (scene, image) order.
Result<std::vector<SiteJob>> build_jobs(const SiteCommandArgs& a, const BopDataset& ds, int& problems) {
  RequestOptions o;
  o.depth_png = a.depth_png;
  o.search = a.search;
  o.class_ids = comma_list(a.models);
  std::vector<SiteJob> jobs;
  auto add = [&](int scene, int im, v1::QueueJob& qj) {
    qj.set_site(a.site);
    qj.set_scene_id(scene);
    qj.set_im_id(im);
    std::string content;
    qj.SerializeToString(&content);  // without the id: the id is made from it
    const std::string hash = server::sha256_hex(content).substr(0, 24);
    for (int rep = 0; rep < a.repeat; ++rep) {
      char prefix[96];
      std::snprintf(prefix, sizeof prefix, "%s/%d/%d/", a.site.c_str(), scene, im);
      SiteJob j;
      j.scene_id = scene, j.im_id = im;
      j.id = prefix + hash + (a.repeat > 1 ? "/" + std::to_string(rep) : "");
      qj.set_job_id(j.id);
      qj.SerializeToString(&j.bytes);
      jobs.push_back(std::move(j));
    }
  };
  if (!a.hypotheses.empty()) {
    auto images = image_jobs(a.hypotheses, a.scene, a.im_id, nullptr, "hvs site", problems);
    if (!images) return images.error();
    for (const ImageJob& ij : *images) {
      auto req = verify_request_for(ds, ij, o);
      if (!req) {
        std::fprintf(stderr, "hvs site: scene %d image %d skipped: %s\n", ij.scene_id, ij.im_id, req.message().c_str());
        ++problems;
        continue;
      }
      v1::QueueJob qj;
      *qj.mutable_verify() = std::move(*req);
      add(ij.scene_id, ij.im_id, qj);
    }
  } else {
    auto images = pipeline::dataset_images(ds, a.scene, a.im_id);
    if (!images) return images.error();
    for (const auto& [file, message] : images->problems) {
      std::fprintf(stderr, "hvs site: %s\n", message.c_str());
      ++problems;
    }
    for (const auto& [key, cam] : images->cameras) {
      auto req = recognize_request_for(ds, key.first, key.second, cam, o);
      if (!req) {
        std::fprintf(stderr, "hvs site: scene %d image %d skipped: %s\n", key.first, key.second, req.message().c_str());
        ++problems;
        continue;
      }
      v1::QueueJob qj;
      *qj.mutable_recognize() = std::move(*req);
      add(key.first, key.second, qj);
    }
  }
  if (jobs.empty()) return Error{"no image to send"};
  return jobs;
}

}  // namespace

int run_site(const SiteCommandArgs& a) {
  auto fail = [](const std::string& m) {
    std::fprintf(stderr, "hvs site: %s\n", m.c_str());
    return 2;
  };
  if (!server::valid_site_name(a.site)) return fail("--site " + a.site + ": a name of letters, digits, '-' and '_' (at most 64)");
  if (!(a.timeout_s > 0)) return fail("--timeout-s must be > 0");
  auto ds = open_bop_dataset(a.dataset);
  if (!ds) return fail(ds.message());
  int problems = 0;
  auto jobs = build_jobs(a, *ds, problems);
  if (!jobs) return fail(jobs.message());

  // The journal: results already collected by an earlier run.
  const fs::path journal = a.journal.empty() ? fs::path(a.out + ".journal") : fs::path(a.journal);
  std::error_code ec;
  fs::create_directories(journal, ec);
  if (ec) return fail("--journal " + journal.string() + ": " + ec.message());
  std::map<std::string, v1::QueueResult> results;  // job id -> its result
  std::map<std::string, const SiteJob*> wanted;
  for (const SiteJob& j : *jobs) wanted[j.id] = &j;
  for (const SiteJob& j : *jobs) {
    const fs::path p = journal / journal_file_of(j.id);
    if (!fs::exists(p)) continue;
    auto bytes = detail::read_file_bytes(p.string());
    v1::QueueResult r;
    if (bytes && r.ParseFromString(*bytes) && r.job_id() == j.id) results[j.id] = std::move(r);
  }

  queue::JobQueueParams jp;
  if (Status s = queue_credentials(a.queue, jp); !s) return fail(s.message());
  jp.role = queue::Role::Site;
  jp.inbox_prefix = "_INBOX." + a.site;  // the replies only this site may read (deploy/nats/hub.conf)
  std::string subject = "hvs.jobs." + a.site;
  queue::JobQueueParams rp = jp;  // the results: the site's consumer of HVS_RESULTS
  rp.stream = "HVS_RESULTS";
  rp.subjects = "hvs.results.>";
  rp.durable = a.site;
  rp.filter_subject = "hvs.results." + a.site;
  if (!a.hub_domain.empty()) {  // a leaf node: the jobs stay on it (its own stream) until the hub sources them
    jp.role = queue::Role::Worker;  // the leaf is the site's own server: it makes the stream
    jp.stream = "HVS_EDGE";
    jp.subjects = "hvs.edge.>";
    jp.durable.clear();
    jp.work_queue = false;
    subject = "hvs.edge." + a.site;
    rp.domain = a.hub_domain;
  }
  auto jq = queue::JobQueue::open(jp);
  if (!jq) return fail(jq.message());
  int published = 0, already = 0;
  std::map<std::string, Clock::time_point> sent;  // job id -> when this run published it (latency)
  std::vector<double> latency_s, worker_s;
  {
    Progress bar("publish", static_cast<long>(jobs->size() - results.size()), a.progress);
    for (const SiteJob& j : *jobs) {
      if (results.count(j.id)) continue;
      sent[j.id] = Clock::now();
      auto p = (*jq)->publish(subject, j.bytes, j.id);
      bar.tick();
      if (!p) {
        if (p.error().code != ErrorCode::ResourceExhausted)
          return fail(p.message());  // permission denied, no stream, the server away: nothing more can go
        std::fprintf(stderr, "hvs site: scene %d image %d: %s\n", j.scene_id, j.im_id, p.message().c_str());
        ++problems;
        wanted.erase(j.id);
        continue;
      }
      ++(p->duplicate ? already : published);
    }
  }
  std::fprintf(stderr, "hvs site %s: %zu job(s): %d published, %d queued before, %zu answered before\n",
               a.site.c_str(), jobs->size(), published, already, results.size());

  // Collect until every job has its result, or nothing came for timeout_s.
  auto rq = queue::JobQueue::open(rp);
  if (!rq) return fail(rq.message());
  auto missing = [&] {
    size_t n = 0;
    for (const auto& [id, j] : wanted) n += !results.count(id);
    return n;
  };
  {
    Progress bar("results", static_cast<long>(wanted.size()), a.progress);
    bar.tick(static_cast<long>(wanted.size() - missing()));
    auto last = Clock::now();
    std::string waiting_for;
    while (missing() > 0 && std::chrono::duration<double>(Clock::now() - last).count() < a.timeout_s) {
      auto got = (*rq)->fetch(16, 1.0);
      if (!got) {
        if (got.error().code == ErrorCode::InvalidArgument) return fail(got.message());  // permission denied
        if (got.message() != waiting_for && got.error().code != ErrorCode::NotFound)
          std::fprintf(stderr, "hvs site: %s; retrying\n", got.message().c_str());
        waiting_for = got.message();  // NotFound: no worker has answered this site yet
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        continue;
      }
      for (queue::Job& m : *got) {
        v1::QueueResult r;
        if (!r.ParseFromString(m.data()) || r.job_id().empty()) {
          std::fprintf(stderr, "hvs site: a result on %s is not an hvs.v1.QueueResult; dropped\n", m.subject().c_str());
          (void)m.ack();
          continue;
        }
        if (!results.count(r.job_id())) {
          if (Status s = write_durably(journal / journal_file_of(r.job_id()), m.data()); !s) return fail(s.message());  // not acked
          if (wanted.count(r.job_id())) {
            bar.tick();
            last = Clock::now();
            if (auto t = sent.find(r.job_id()); t != sent.end())
              latency_s.push_back(std::chrono::duration<double>(last - t->second).count());
            worker_s.push_back(r.seconds());
          }
          results[r.job_id()] = r;
        }
        if (Status s = m.ack(); !s) std::fprintf(stderr, "hvs site: %s\n", s.message().c_str());
      }
    }
  }

  // The CSV and report of every job answered, in image order.
  std::vector<BopResultRow> rows;
  std::string report = "[";
  int answered = 0, failed = 0;
  for (const SiteJob& j : *jobs) {
    auto it = results.find(j.id);
    if (!wanted.count(j.id) || it == results.end()) continue;
    v1::QueueResult r = it->second;
    ++answered;
    if (r.error_code()) {
      std::fprintf(stderr, "hvs site: scene %d image %d: error %d: %s (worker %s)\n", j.scene_id, j.im_id,
                   r.error_code(), r.error_message().c_str(), r.worker().c_str());
      ++failed;
    } else if (r.has_verify()) {
      accepted_rows(r.verify(), j.scene_id, j.im_id, r.seconds(), rows);
    } else if (r.has_recognize()) {
      recognized_rows(r.recognize(), j.scene_id, j.im_id, r.seconds(), rows);
    }
    if (!a.report.empty()) {
      if (r.has_verify()) r.mutable_verify()->clear_scene_glb();
      if (r.has_recognize()) r.mutable_recognize()->clear_scene_glb();
      report += (report.size() > 1 ? ",\n" : "\n") + to_json(r);
    }
  }
  if (fs::path(a.out).has_parent_path()) fs::create_directories(fs::path(a.out).parent_path(), ec);
  if (Status s = write_bop_results(a.out, rows); !s) return fail(s.message());
  if (!a.report.empty()) std::ofstream(a.report) << report << "\n]\n";
  const size_t outstanding = missing();
  std::fprintf(stderr, "hvs site %s: %d of %zu image(s) answered (%d with an error), %zu row(s)%s\n", a.site.c_str(),
               answered, wanted.size(), failed, rows.size(),
               outstanding ? (", " + std::to_string(outstanding) + " still outstanding: run again to collect them").c_str()
                           : "");
  auto quantile = [](std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[static_cast<size_t>(std::min<double>(v.size() - 1, std::floor(q * static_cast<double>(v.size()))))];
  };
  if (!latency_s.empty())
    std::fprintf(stderr, "hvs site %s: latency from publish to result p50 %.3f s, p99 %.3f s; in the worker p50 %.3f s, "
                 "p99 %.3f s (%zu frame(s))\n",
                 a.site.c_str(), quantile(latency_s, 0.5), quantile(latency_s, 0.99), quantile(worker_s, 0.5),
                 quantile(worker_s, 0.99), latency_s.size());
  if (outstanding) return 3;
  return failed || problems ? 1 : 0;
}

}  // namespace hvs::app
