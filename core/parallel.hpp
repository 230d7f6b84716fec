#pragma once
// Work spread over the cores, for the few loops where it pays (CPU tiles, scene cells, closest-point tables,
// recognize's (segment, model) pairs and model tables). Tasks must write disjoint outputs; then the results do
// not depend on the threads. The calling thread works too.
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <thread>
#include <vector>

#include "core/result.hpp"

namespace hvs {

/// `requested` when > 0, else one per core (at least 1).
inline size_t worker_count(size_t requested = 0) {
  return requested > 0 ? requested : std::max<size_t>(1, std::thread::hardware_concurrency());
}

/// f(i) for every i in [0, n) on up to `threads` threads (0: one per core), each taking the next index not yet
/// taken, so that long and short tasks balance.
template <class F>
void parallel_for(size_t n, F&& f, size_t threads = 0) {
  const size_t t = std::min(n, worker_count(threads));
  if (t <= 1) {
    for (size_t i = 0; i < n; ++i) f(i);
    return;
  }
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t i = next++; i < n; i = next++) f(i);
  };
  std::vector<std::thread> pool;
  pool.reserve(t - 1);
  for (size_t k = 1; k < t; ++k) pool.emplace_back(work);
  work();
  for (std::thread& th : pool) th.join();
}

/// parallel_for over tasks that may fail: f(i) returns a Status. Every task runs; the result is the first failure
/// in index order, whatever the threads did, else Ok.
template <class F>
Status parallel_for_status(size_t n, F&& f, size_t threads = 0) {
  std::vector<Status> status(n);
  parallel_for(n, [&](size_t i) { status[i] = f(i); }, threads);
  for (Status& s : status)
    if (!s) return s;
  return {};
}

/// f(part, begin, end) for `parts` contiguous ranges of [0, n) (part k: [n k / parts, n (k + 1) / parts)),
/// one thread each.
template <class F>
void parallel_ranges(size_t n, size_t parts, F&& f) {
  parts = std::max<size_t>(1, parts);
  std::vector<std::thread> pool;
  pool.reserve(parts - 1);
  for (size_t k = 1; k < parts; ++k) pool.emplace_back([&f, k, n, parts] { f(k, n * k / parts, n * (k + 1) / parts); });
  f(size_t{0}, size_t{0}, n / parts);
  for (std::thread& th : pool) th.join();
}

}  // namespace hvs
