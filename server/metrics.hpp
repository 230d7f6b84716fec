#pragma once
// Prometheus metrics: counters, gauges and histograms in a thread-safe registry, written out in the text
// exposition format 0.0.4 (https://prometheus.io/docs/instrumenting/exposition_formats/).
#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace hvs::server {

/// Label name -> value. Order does not matter: {a,b} and {b,a} name the same series.
using Labels = std::vector<std::pair<std::string, std::string>>;

/// The Content-Type to serve MetricsRegistry::exposition() with.
inline constexpr const char* kMetricsContentType = "text/plain; version=0.0.4; charset=utf-8";

/// {0.001, 0.0025, ..., 5, 10} [s]: request latencies from a millisecond to ten seconds.
std::vector<double> default_latency_buckets_s();

/// Only goes up. inc() with a negative or NaN amount is ignored.
class Counter {
 public:
  void inc(double amount = 1.0);
  double value() const { return value_.load(std::memory_order_relaxed); }

 private:
  std::atomic<double> value_{0.0};
};

class Gauge {
 public:
  void set(double v) { value_.store(v, std::memory_order_relaxed); }
  void inc(double amount = 1.0) { value_.fetch_add(amount, std::memory_order_relaxed); }
  void dec(double amount = 1.0) { value_.fetch_sub(amount, std::memory_order_relaxed); }
  double value() const { return value_.load(std::memory_order_relaxed); }

 private:
  std::atomic<double> value_{0.0};
};

/// Counts observations into buckets by upper bound (le); +Inf is always the last bucket.
class Histogram {
 public:
  explicit Histogram(std::vector<double> upper_bounds);  ///< strictly increasing, finite (+Inf is implied)
  void observe(double v);  ///< NaN is ignored

  struct Snapshot {
    std::vector<double> upper_bounds;     ///< the finite bounds, then +Inf
    std::vector<std::uint64_t> cumulative;  ///< observations <= each bound
    double sum = 0.0;
    std::uint64_t count = 0;
  };
  Snapshot snapshot() const;  ///< consistent: cumulative.back() == count

 private:
  std::vector<double> bounds_;  // finite bounds, ascending
  mutable std::mutex mutex_;
  std::vector<std::uint64_t> counts_;  // per bucket, not cumulative; one more than bounds_ (+Inf)
  double sum_ = 0.0;
  std::uint64_t count_ = 0;
};

/// Owns every metric; references it hands out stay valid for its lifetime. All methods are thread-safe.
/// Asking again with the same name and labels returns the same object. Programmer errors throw
/// std::invalid_argument: a metric name not matching [a-zA-Z_:][a-zA-Z0-9_:]*, a label name not matching
/// [a-zA-Z_][a-zA-Z0-9_]* (or starting with "__", or "le" on a histogram), a label given twice, a name
/// already registered as another type, or histogram buckets not strictly increasing or different from the
/// ones the family was first registered with. The first help text given for a name is the one kept.
class MetricsRegistry {
 public:
  Counter& counter(const std::string& name, const std::string& help, const Labels& labels = {});
  Gauge& gauge(const std::string& name, const std::string& help, const Labels& labels = {});
  Histogram& histogram(const std::string& name, const std::string& help, const Labels& labels = {},
                       const std::vector<double>& buckets = default_latency_buckets_s());

  /// Every family in name order (# HELP, # TYPE, then its series in label order).
  std::string exposition() const;

 private:
  enum class Type { counter, gauge, histogram };
  struct Family {
    Type type;
    std::string help;
    std::vector<double> buckets;  // histograms only
    std::map<Labels, std::unique_ptr<Counter>> counters;
    std::map<Labels, std::unique_ptr<Gauge>> gauges;
    std::map<Labels, std::unique_ptr<Histogram>> histograms;
  };
  Family& family(const std::string& name, const std::string& help, Type type, Labels& labels);

  mutable std::mutex mutex_;
  std::map<std::string, Family> families_;
};

/// A double as Prometheus parses it: shortest round-trip text, "+Inf", "-Inf", "NaN".
std::string format_metric_value(double v);

}  // namespace hvs::server
