#pragma once
// Timing for the benchmarks: the median wall time of repeated runs (the machines are noisy).
#include <algorithm>
#include <chrono>
#include <functional>
#include <vector>

namespace hvs::bench {

inline double median_seconds(int repeats, const std::function<void()>& fn) {
  std::vector<double> t;
  for (int r = 0; r < repeats; ++r) {
    const auto a = std::chrono::steady_clock::now();
    fn();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

}  // namespace hvs::bench
