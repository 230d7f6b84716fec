#include "server/metrics.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <stdexcept>

namespace hvs::server {

namespace {

bool valid_name(const std::string& s, bool allow_colon) {
  auto head = [&](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_' || (allow_colon && c == ':');
  };
  if (s.empty() || !head(s[0])) return false;
  return std::all_of(s.begin() + 1, s.end(), [&](char c) { return head(c) || (c >= '0' && c <= '9'); });
}

/// Label values: backslash, double quote and line feed escaped. Help text: backslash and line feed.
std::string escape(const std::string& s, bool quote) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    if (c == '\\') out += "\\\\";
    else if (c == '\n') out += "\\n";
    else if (c == '"' && quote) out += "\\\"";
    else out += c;
  }
  return out;
}

/// `{a="x",b="y"}` with an optional extra label (le) at the end; "" when there are none.
std::string label_text(const Labels& labels, const std::string& extra_name = "", const std::string& extra = "") {
  std::string out;
  for (const auto& [name, value] : labels) out += (out.empty() ? "" : ",") + name + "=\"" + escape(value, true) + "\"";
  if (!extra_name.empty()) out += (out.empty() ? "" : ",") + extra_name + "=\"" + extra + "\"";
  return out.empty() ? out : "{" + out + "}";
}

}  // namespace

std::vector<double> default_latency_buckets_s() {
  return {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10};
}

std::string format_metric_value(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buf[64];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc() ? std::string(buf, end) : "NaN";
}

void Counter::inc(double amount) {
  if (amount >= 0) value_.fetch_add(amount, std::memory_order_relaxed);  // false for NaN too
}

Histogram::Histogram(std::vector<double> upper_bounds) : bounds_(std::move(upper_bounds)) {
  if (!bounds_.empty() && std::isinf(bounds_.back()) && bounds_.back() > 0) bounds_.pop_back();
  for (std::size_t i = 0; i < bounds_.size(); ++i)
    if (!std::isfinite(bounds_[i]) || (i > 0 && !(bounds_[i] > bounds_[i - 1])))
      throw std::invalid_argument("histogram buckets must be finite and strictly increasing");
  counts_.assign(bounds_.size() + 1, 0);
}

void Histogram::observe(double v) {
  if (std::isnan(v)) return;
  std::size_t bucket = static_cast<std::size_t>(std::lower_bound(bounds_.begin(), bounds_.end(), v) - bounds_.begin());
  std::lock_guard<std::mutex> lock(mutex_);
  ++counts_[bucket];
  sum_ += v;
  ++count_;
}

Histogram::Snapshot Histogram::snapshot() const {
  Snapshot s;
  s.upper_bounds = bounds_;
  s.upper_bounds.push_back(INFINITY);
  std::lock_guard<std::mutex> lock(mutex_);
  std::uint64_t total = 0;
  for (std::uint64_t c : counts_) s.cumulative.push_back(total += c);
  s.sum = sum_;
  s.count = count_;
  return s;
}

MetricsRegistry::Family& MetricsRegistry::family(const std::string& name, const std::string& help, Type type,
                                                 Labels& labels) {
  if (!valid_name(name, true)) throw std::invalid_argument("bad metric name '" + name + "'");
  std::sort(labels.begin(), labels.end());
  for (std::size_t i = 0; i < labels.size(); ++i) {
    const std::string& label = labels[i].first;
    if (!valid_name(label, false) || label.rfind("__", 0) == 0 || (type == Type::histogram && label == "le"))
      throw std::invalid_argument("bad label name '" + label + "' on metric '" + name + "'");
    if (i > 0 && labels[i - 1].first == label)
      throw std::invalid_argument("label '" + label + "' given twice on metric '" + name + "'");
  }
  auto [it, fresh] = families_.try_emplace(name, Family{type, help, {}, {}, {}, {}});
  if (!fresh && it->second.type != type)
    throw std::invalid_argument("metric '" + name + "' is already registered with another type");
  return it->second;
}

Counter& MetricsRegistry::counter(const std::string& name, const std::string& help, const Labels& labels) {
  Labels key = labels;
  std::lock_guard<std::mutex> lock(mutex_);
  auto& slot = family(name, help, Type::counter, key).counters[key];
  if (!slot) slot = std::make_unique<Counter>();
  return *slot;
}

Gauge& MetricsRegistry::gauge(const std::string& name, const std::string& help, const Labels& labels) {
  Labels key = labels;
  std::lock_guard<std::mutex> lock(mutex_);
  auto& slot = family(name, help, Type::gauge, key).gauges[key];
  if (!slot) slot = std::make_unique<Gauge>();
  return *slot;
}

Histogram& MetricsRegistry::histogram(const std::string& name, const std::string& help, const Labels& labels,
                                      const std::vector<double>& buckets) {
  Labels key = labels;
  Histogram probe(buckets);  // validates the bounds before anything is registered
  std::vector<double> bounds = probe.snapshot().upper_bounds;
  bounds.pop_back();
  std::lock_guard<std::mutex> lock(mutex_);
  Family& fam = family(name, help, Type::histogram, key);
  if (fam.histograms.empty()) fam.buckets = bounds;
  else if (fam.buckets != bounds)
    throw std::invalid_argument("metric '" + name + "' is already registered with other buckets");
  auto& slot = fam.histograms[key];
  if (!slot) slot = std::make_unique<Histogram>(bounds);
  return *slot;
}

std::string MetricsRegistry::exposition() const {
  static const char* const kTypeNames[] = {"counter", "gauge", "histogram"};
  std::string out;
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& [name, fam] : families_) {
    out += "# HELP " + name + " " + escape(fam.help, false) + "\n";
    out += "# TYPE " + name + " " + kTypeNames[static_cast<int>(fam.type)] + "\n";
    for (const auto& [labels, c] : fam.counters)
      out += name + label_text(labels) + " " + format_metric_value(c->value()) + "\n";
    for (const auto& [labels, g] : fam.gauges)
      out += name + label_text(labels) + " " + format_metric_value(g->value()) + "\n";
    for (const auto& [labels, h] : fam.histograms) {
      Histogram::Snapshot s = h->snapshot();
      for (std::size_t i = 0; i < s.upper_bounds.size(); ++i)
        out += name + "_bucket" + label_text(labels, "le", format_metric_value(s.upper_bounds[i])) + " " +
               std::to_string(s.cumulative[i]) + "\n";
      out += name + "_sum" + label_text(labels) + " " + format_metric_value(s.sum) + "\n";
      out += name + "_count" + label_text(labels) + " " + std::to_string(s.count) + "\n";
    }
  }
  return out;
}

}  // namespace hvs::server
