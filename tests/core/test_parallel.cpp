// core/parallel.hpp: every index exactly once, whatever the thread count; ranges that tile [0, n).
#include <gtest/gtest.h>

#include <atomic>
#include <vector>

#include "core/parallel.hpp"

using namespace hvs;

TEST(Parallel, EveryIndexOnceWhateverTheThreads) {
  for (size_t n : {size_t{0}, size_t{1}, size_t{7}, size_t{1000}})
    for (size_t threads : {size_t{0}, size_t{1}, size_t{2}, size_t{5}, size_t{64}}) {
      std::vector<std::atomic<int>> seen(n);
      parallel_for(n, [&](size_t i) { ++seen[i]; }, threads);
      for (size_t i = 0; i < n; ++i) ASSERT_EQ(seen[i].load(), 1) << "n " << n << " threads " << threads << " i " << i;
    }
  EXPECT_GE(worker_count(), 1u);
  EXPECT_EQ(worker_count(3), 3u);
}

TEST(Parallel, RangesTileTheInterval) {
  for (size_t n : {size_t{0}, size_t{1}, size_t{10}, size_t{481}})
    for (size_t parts : {size_t{0}, size_t{1}, size_t{2}, size_t{3}, size_t{8}}) {
      std::vector<std::atomic<int>> seen(n);
      std::vector<std::atomic<int>> called(std::max<size_t>(parts, 1));
      parallel_ranges(n, parts, [&](size_t part, size_t begin, size_t end) {
        ++called[part];
        EXPECT_LE(begin, end);
        for (size_t i = begin; i < end; ++i) ++seen[i];
      });
      for (auto& c : called) EXPECT_EQ(c.load(), 1) << "n " << n << " parts " << parts;
      for (size_t i = 0; i < n; ++i) ASSERT_EQ(seen[i].load(), 1) << "n " << n << " parts " << parts << " i " << i;
    }
}
