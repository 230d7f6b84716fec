// HttpServer and MetricsRegistry over real loopback sockets, with a plain socket client written here.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "server/http_server.hpp"
#include "server/metrics.hpp"

namespace hvs::server {
namespace {

using namespace std::chrono_literals;

int connect_to(int port, int timeout_ms = 5000) {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
  timeval tv{timeout_ms / 1000, (timeout_ms % 1000) * 1000};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

bool send_text(int fd, const std::string& s) {
  for (std::size_t off = 0; off < s.size();) {
    ssize_t n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
    if (n <= 0) return false;
    off += static_cast<std::size_t>(n);
  }
  return true;
}

/// Everything the server sends until it closes (or the receive timeout passes).
std::string read_all(int fd) {
  std::string out;
  char buf[65536];
  for (;;) {
    ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

struct Reply {
  int status = 0;
  std::string status_line;
  std::map<std::string, std::string> headers;  // lowercased names
  std::string body;
};

Reply parse_reply(const std::string& raw) {
  Reply r;
  std::size_t end = raw.find("\r\n\r\n");
  if (end == std::string::npos) return r;
  std::istringstream head(raw.substr(0, end));
  std::getline(head, r.status_line);
  if (!r.status_line.empty() && r.status_line.back() == '\r') r.status_line.pop_back();
  if (r.status_line.size() >= 12) r.status = std::atoi(r.status_line.c_str() + 9);
  for (std::string line; std::getline(head, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string name = line.substr(0, colon);
    for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    r.headers[name] = line.substr(line.find_first_not_of(' ', colon + 1));
  }
  r.body = raw.substr(end + 4);
  return r;
}

/// Sends `raw` on a fresh connection and returns the parsed reply.
Reply round_trip(int port, const std::string& raw) {
  int fd = connect_to(port);
  if (fd < 0) return {};
  send_text(fd, raw);
  std::string got = read_all(fd);
  ::close(fd);
  return parse_reply(got);
}

Reply get(int port, const std::string& path) {
  return round_trip(port, "GET " + path + " HTTP/1.1\r\nHost: localhost\r\n\r\n");
}

/// The value on the line that starts with `series ` in an exposition; NaN when absent.
double sample(const std::string& text, const std::string& series) {
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (line.rfind(series + " ", 0) == 0) return std::stod(line.substr(series.size() + 1));
  return NAN;
}

// ---------------------------------------------------------------------------------------------- registry

TEST(HttpMetricsRegistry, CountersAndGaugesAppearWithHelpAndType) {
  MetricsRegistry reg;
  reg.counter("hvs_requests_total", "Requests served.", {{"method", "verify"}}).inc();
  reg.counter("hvs_requests_total", "Requests served.", {{"method", "verify"}}).inc(2);
  reg.counter("hvs_requests_total", "Requests served.", {{"method", "render"}}).inc();
  Gauge& g = reg.gauge("hvs_queue_depth", "Queued frames.");
  g.set(5);
  g.inc(2);
  g.dec();
  std::string text = reg.exposition();
  EXPECT_NE(text.find("# HELP hvs_requests_total Requests served.\n# TYPE hvs_requests_total counter\n"),
            std::string::npos)
      << text;
  EXPECT_EQ(sample(text, "hvs_requests_total{method=\"verify\"}"), 3.0);
  EXPECT_EQ(sample(text, "hvs_requests_total{method=\"render\"}"), 1.0);
  EXPECT_NE(text.find("# TYPE hvs_queue_depth gauge\nhvs_queue_depth 6\n"), std::string::npos) << text;
  // One # HELP per family, however many series it has.
  EXPECT_EQ(text.find("# HELP hvs_requests_total"), text.rfind("# HELP hvs_requests_total"));
}

TEST(HttpMetricsRegistry, SameNameAndLabelsIsTheSameObject) {
  MetricsRegistry reg;
  Counter& a = reg.counter("c_total", "c", {{"x", "1"}, {"y", "2"}});
  Counter& b = reg.counter("c_total", "c", {{"y", "2"}, {"x", "1"}});  // order does not matter
  Counter& other = reg.counter("c_total", "c", {{"x", "1"}, {"y", "3"}});
  EXPECT_EQ(&a, &b);
  EXPECT_NE(&a, &other);
  a.inc(4);
  EXPECT_EQ(b.value(), 4.0);
  EXPECT_EQ(other.value(), 0.0);
  a.inc(-1);  // counters only go up
  EXPECT_EQ(a.value(), 4.0);
  EXPECT_EQ(&reg.histogram("h", "h", {{"k", "v"}}), &reg.histogram("h", "h", {{"k", "v"}}));
}

TEST(HttpMetricsRegistry, HistogramBucketsAreCumulativeWithSumAndCount) {
  MetricsRegistry reg;
  Histogram& h = reg.histogram("hvs_latency_seconds", "Latency.", {{"stage", "render"}});
  const std::vector<double> values = {0.0005, 0.003, 0.003, 0.01, 0.2, 20.0};
  double sum = 0;
  for (double v : values) h.observe(v), sum += v;
  std::string text = reg.exposition();
  const std::map<std::string, double> expected = {
      {"0.001", 1}, {"0.0025", 1}, {"0.005", 3}, {"0.01", 4}, {"0.025", 4}, {"0.05", 4}, {"0.1", 4},
      {"0.25", 5},  {"0.5", 5},    {"1", 5},     {"2.5", 5},  {"5", 5},     {"10", 5},   {"+Inf", 6}};
  for (const auto& [le, count] : expected)
    EXPECT_EQ(sample(text, "hvs_latency_seconds_bucket{stage=\"render\",le=\"" + le + "\"}"), count)
        << "le=" << le << "\n" << text;
  EXPECT_DOUBLE_EQ(sample(text, "hvs_latency_seconds_sum{stage=\"render\"}"), sum);
  EXPECT_EQ(sample(text, "hvs_latency_seconds_count{stage=\"render\"}"), 6.0);
  EXPECT_NE(text.find("# TYPE hvs_latency_seconds histogram\n"), std::string::npos);
  // The buckets come out in ascending order, +Inf last.
  EXPECT_LT(text.find("le=\"0.001\""), text.find("le=\"10\""));
  EXPECT_LT(text.find("le=\"10\""), text.find("le=\"+Inf\""));

  Histogram::Snapshot s = h.snapshot();
  EXPECT_EQ(s.cumulative.back(), s.count);
  EXPECT_TRUE(std::isinf(s.upper_bounds.back()));
}

TEST(HttpMetricsRegistry, EscapesLabelValuesAndHelp) {
  MetricsRegistry reg;
  reg.counter("e_total", "line one\nback\\slash \"quoted\"", {{"path", "a\"b\\c\nd"}}).inc();
  std::string text = reg.exposition();
  EXPECT_NE(text.find("# HELP e_total line one\\nback\\\\slash \"quoted\"\n"), std::string::npos) << text;
  EXPECT_NE(text.find("e_total{path=\"a\\\"b\\\\c\\nd\"} 1\n"), std::string::npos) << text;
}

TEST(HttpMetricsRegistry, RejectsBadNamesAndConflicts) {
  MetricsRegistry reg;
  EXPECT_THROW(reg.counter("1abc", "x"), std::invalid_argument);
  EXPECT_THROW(reg.counter("a-b", "x"), std::invalid_argument);
  EXPECT_THROW(reg.counter("ok", "x", {{"bad-label", "v"}}), std::invalid_argument);
  EXPECT_THROW(reg.counter("ok", "x", {{"__reserved", "v"}}), std::invalid_argument);
  EXPECT_THROW(reg.counter("ok", "x", {{"a", "1"}, {"a", "2"}}), std::invalid_argument);
  EXPECT_THROW(reg.histogram("h", "x", {{"le", "1"}}), std::invalid_argument);
  EXPECT_THROW(reg.histogram("h", "x", {}, {1.0, 0.5}), std::invalid_argument);
  EXPECT_NO_THROW(reg.counter("ns:sub_total", "colons are fine in metric names"));
  reg.gauge("g", "x");
  EXPECT_THROW(reg.counter("g", "x"), std::invalid_argument);
  reg.histogram("h2", "x", {}, {1, 2});
  EXPECT_THROW(reg.histogram("h2", "x", {{"a", "b"}}, {1, 3}), std::invalid_argument);
  // Nothing half-registered by the failures.
  EXPECT_EQ(reg.exposition().find("1abc"), std::string::npos);
}

TEST(HttpMetricsRegistry, FormatsValuesSoTheyParseBack) {
  EXPECT_EQ(format_metric_value(INFINITY), "+Inf");
  EXPECT_EQ(format_metric_value(-INFINITY), "-Inf");
  EXPECT_EQ(format_metric_value(NAN), "NaN");
  EXPECT_EQ(format_metric_value(1.0), "1");
  EXPECT_EQ(format_metric_value(0.25), "0.25");
  for (double v : {0.1, 1e-5, 123456789.125, 1e300, -3.5, 2.0 / 3.0})
    EXPECT_EQ(std::stod(format_metric_value(v)), v) << format_metric_value(v);
}

TEST(HttpMetricsRegistry, ConcurrentUpdatesAreNotLost) {
  MetricsRegistry reg;
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t)
    threads.emplace_back([&] {
      for (int i = 0; i < 1000; ++i) {
        reg.counter("n_total", "n").inc();
        reg.histogram("l", "l").observe(0.003);
      }
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(reg.counter("n_total", "n").value(), 8000.0);
  EXPECT_EQ(reg.histogram("l", "l").snapshot().count, 8000u);
}

// ------------------------------------------------------------------------------------------------ server

/// A server with a few routes, for the tests below.
struct TestServer {
  MetricsRegistry registry;
  std::atomic<int> streams_ended{0};
  std::unique_ptr<HttpServer> server;

  explicit TestServer(HttpServerParams params = {}) {
    auto started = HttpServer::start(params, [this](const HttpRequest& req) { return route(req); });
    if (!started) throw std::runtime_error(started.message());
    server = std::move(started.value());
  }
  int port() const { return server->port(); }

  HttpResponse route(const HttpRequest& req) {
    registry.counter("test_requests_total", "Requests.", {{"path", req.path}}).inc();
    HttpResponse res;
    if (req.path == "/metrics") {
      res.content_type = kMetricsContentType;
      res.body = registry.exposition();
    } else if (req.path == "/ok") {
      res.body = "ok";
    } else if (req.path == "/throw") {
      throw std::runtime_error("boom");
    } else if (req.path == "/echo") {
      res.content_type = "application/octet-stream";
      res.headers["X-Method"] = req.method;
      res.headers["X-Remote"] = req.remote;
      res.body = req.body;
    } else if (req.path == "/query") {
      res.body = query_param(req, "name") + "|" + query_param(req, "missing") + "|" + query_param(req, "x");
    } else if (req.path == "/events") {
      res.stream = true;
      res.content_type = "text/event-stream";
      res.streamer = [](const ChunkWriter& write) {
        for (int i = 0; i < 3; ++i)
          if (!write("event: tick\ndata: " + std::to_string(i) + "\n\n")) return false;
        return true;
      };
    } else if (req.path == "/forever") {
      res.stream = true;
      res.content_type = "text/event-stream";
      res.streamer = [this](const ChunkWriter& write) {
        while (write(": ping\n\n")) std::this_thread::sleep_for(20ms);
        ++streams_ended;
        return false;
      };
    } else {
      res.status = 404;
      res.body = "no such page\n";
    }
    return res;
  }
};

TEST(HttpMetricsServer, ServesMetricsOnAFreePort) {
  TestServer ts;
  ASSERT_GT(ts.port(), 0);
  EXPECT_EQ(ts.server->address(), "127.0.0.1:" + std::to_string(ts.port()));
  ts.registry.histogram("demo_seconds", "Demo.").observe(0.02);
  Reply r = get(ts.port(), "/metrics");
  EXPECT_EQ(r.status_line, "HTTP/1.1 200 OK");
  EXPECT_EQ(r.headers["content-type"], "text/plain; version=0.0.4; charset=utf-8");
  EXPECT_EQ(r.headers["connection"], "close");
  EXPECT_EQ(r.headers["content-length"], std::to_string(r.body.size()));
  EXPECT_EQ(sample(r.body, "demo_seconds_bucket{le=\"0.025\"}"), 1.0) << r.body;
  EXPECT_EQ(sample(r.body, "demo_seconds_bucket{le=\"0.01\"}"), 0.0);
  EXPECT_EQ(sample(r.body, "demo_seconds_count"), 1.0);
  EXPECT_EQ(sample(r.body, "test_requests_total{path=\"/metrics\"}"), 1.0);
  // The next scrape sees the first one counted.
  EXPECT_EQ(sample(get(ts.port(), "/metrics").body, "test_requests_total{path=\"/metrics\"}"), 2.0);
}

TEST(HttpMetricsServer, BadRequestsGetTheirStatusAndTheServerGoesOn) {
  HttpServerParams params;
  params.max_body_bytes = 1 << 20;
  TestServer ts(params);
  const std::string big_header(20 * 1024, 'a');
  const std::string nul_garbage("\x00\x01\xff GET \x00\r\n\r\n", 14);
  const std::vector<std::pair<std::string, int>> cases = {
      {"GARBAGE\r\n\r\n", 400},
      {"GET /ok\r\n\r\n", 400},
      {"GET  /ok HTTP/1.1\r\n\r\n", 400},
      {"GET ok HTTP/1.1\r\n\r\n", 400},
      {"GET /ok HTTP/x.y\r\n\r\n", 400},
      {nul_garbage, 400},
      {"GET /ok HTTP/2.0\r\n\r\n", 505},
      {"GET /ok HTTP/1.1\r\nno colon here\r\n\r\n", 400},
      {"GET /ok HTTP/1.1\r\nBad Name: x\r\n\r\n", 400},
      {"POST /echo HTTP/1.1\r\nContent-Length: 12abc\r\n\r\n", 400},
      {"POST /echo HTTP/1.1\r\nContent-Length: 3\r\nContent-Length: 4\r\n\r\nabcd", 400},
      {"POST /echo HTTP/1.1\r\nContent-Length: 2000000\r\n\r\n", 413},
      {"POST /echo HTTP/1.1\r\nContent-Length: 99999999999999999999999\r\n\r\n", 413},
      {"POST /echo HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n", 501},
      {"GET /ok HTTP/1.1\r\nX-Big: " + big_header + "\r\n\r\n", 431},
      {"GET /" + big_header + " HTTP/1.1\r\n", 431},  // no end of head in sight
      {"GET /nowhere HTTP/1.1\r\n\r\n", 404},
      {"GET /throw HTTP/1.1\r\n\r\n", 500},
  };
  for (const auto& [raw, status] : cases) {
    Reply bad = round_trip(ts.port(), raw);
    EXPECT_EQ(bad.status, status) << "request: " << raw.substr(0, 60);
    EXPECT_EQ(bad.status_line.substr(13), reason_phrase(status));
    Reply good = get(ts.port(), "/ok");
    EXPECT_EQ(good.status, 200) << "after: " << raw.substr(0, 60);
    EXPECT_EQ(good.body, "ok");
  }
  EXPECT_NE(round_trip(ts.port(), "GET /throw HTTP/1.1\r\n\r\n").body.find("boom"), std::string::npos);
}

TEST(HttpMetricsServer, MutatedRequestsNeverHurtTheServer) {
  HttpServerParams params;
  params.read_timeout_ms = 100;  // truncated requests wait this long
  params.max_body_bytes = 4096;
  TestServer ts(params);
  const std::string valid =
      "POST /echo?name=x HTTP/1.1\r\nHost: a\r\nContent-Length: 5\r\nX-A: b\r\n\r\nhello";
  std::atomic<int> answered{0}, bad_status{0};
  std::vector<std::thread> clients;
  for (int t = 0; t < 8; ++t)
    clients.emplace_back([&, t] {
      std::mt19937 rng(1000 + t);
      for (int i = 0; i < 40; ++i) {
        std::string raw = valid;
        for (int m = 1 + static_cast<int>(rng() % 4); m > 0; --m) {
          std::size_t at = rng() % raw.size();
          switch (rng() % 3) {
            case 0: raw[at] = static_cast<char>(rng()); break;
            case 1: raw.erase(at, 1 + rng() % 8); break;
            default: raw.insert(at, std::string(1 + rng() % 4, "\r\n: \0%"[rng() % 6])); break;
          }
          if (raw.empty()) raw = "x";
        }
        Reply r = round_trip(ts.port(), raw);
        if (r.status != 0) ++answered;
        if (r.status != 0 && r.status != 200 && r.status != 404 && (r.status < 400 || r.status > 505))
          ++bad_status;
      }
    });
  for (auto& c : clients) c.join();
  EXPECT_EQ(bad_status, 0);
  EXPECT_GT(answered, 0);
  EXPECT_EQ(get(ts.port(), "/ok").status, 200);
}

TEST(HttpMetricsServer, PostBodyArrivesIntact) {
  TestServer ts;
  std::string body(1 << 20, '\0');
  std::mt19937 rng(7);
  for (char& c : body) c = static_cast<char>(rng());
  Reply r = round_trip(ts.port(), "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: " + std::to_string(body.size()) +
                                    "\r\nContent-Type: application/octet-stream\r\n\r\n" + body);
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.headers["x-method"], "POST");
  EXPECT_EQ(r.headers["x-remote"].rfind("127.0.0.1:", 0), 0u) << r.headers["x-remote"];
  ASSERT_EQ(r.body.size(), body.size());
  EXPECT_TRUE(r.body == body);
}

TEST(HttpMetricsServer, ExpectContinueGetsAnInterimResponse) {
  TestServer ts;
  int fd = connect_to(ts.port());
  ASSERT_GE(fd, 0);
  send_text(fd, "PUT /echo HTTP/1.1\r\nContent-Length: 5\r\nExpect: 100-continue\r\n\r\n");
  char buf[64] = {};
  ssize_t n = ::recv(fd, buf, sizeof buf - 1, 0);
  ASSERT_GT(n, 0);
  EXPECT_EQ(std::string(buf, static_cast<std::size_t>(n)), "HTTP/1.1 100 Continue\r\n\r\n");
  send_text(fd, "hello");
  Reply r = parse_reply(read_all(fd));
  ::close(fd);
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body, "hello");
}

TEST(HttpMetricsServer, QueryParametersArePercentDecoded) {
  TestServer ts;
  Reply r = get(ts.port(), "/query?x=1&name=a%20b+c%2Fd&empty=");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body, "a b c/d||1");
  HttpRequest req;
  req.query = "k=%zz&k2=%4";
  EXPECT_EQ(query_param(req, "k"), "%zz");  // a malformed escape stays as written
  EXPECT_EQ(query_param(req, "k2"), "%4");
}

TEST(HttpMetricsServer, HeadGetsHeadersOnly) {
  TestServer ts;
  Reply r = round_trip(ts.port(), "HEAD /ok HTTP/1.1\r\n\r\n");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.headers["content-length"], "2");
  EXPECT_EQ(r.body, "");
}

TEST(HttpMetricsServer, StreamsServerSentEvents) {
  TestServer ts;
  Reply r = get(ts.port(), "/events");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.headers["content-type"], "text/event-stream");
  EXPECT_EQ(r.headers["cache-control"], "no-cache");
  EXPECT_EQ(r.headers.count("content-length"), 0u);
  EXPECT_EQ(r.body, "event: tick\ndata: 0\n\nevent: tick\ndata: 1\n\nevent: tick\ndata: 2\n\n");
}

TEST(HttpMetricsServer, StopEndsOpenStreamsPromptly) {
  TestServer ts;
  int fd = connect_to(ts.port());
  ASSERT_GE(fd, 0);
  send_text(fd, "GET /forever HTTP/1.1\r\n\r\n");
  std::string got;
  char buf[4096];
  while (got.find(": ping\n\n") == std::string::npos) {
    ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    ASSERT_GT(n, 0);
    got.append(buf, static_cast<std::size_t>(n));
  }
  EXPECT_EQ(got.rfind("HTTP/1.1 200 OK\r\n", 0), 0u);
  auto t0 = std::chrono::steady_clock::now();
  ts.server->stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
  EXPECT_EQ(ts.streams_ended, 1);  // the streamer returned before stop() did
  EXPECT_TRUE(ts.server->stopping());
  read_all(fd);  // returns: the server closed its end
  ::close(fd);
  ts.server->stop();  // idempotent
  EXPECT_LT(connect_to(ts.port(), 500), 0);
}

TEST(HttpMetricsServer, StreamEndsWhenTheClientGoes) {
  TestServer ts;
  int fd = connect_to(ts.port());
  ASSERT_GE(fd, 0);
  send_text(fd, "GET /forever HTTP/1.1\r\n\r\n");
  char buf[256];
  ASSERT_GT(::recv(fd, buf, sizeof buf, 0), 0);
  ::close(fd);
  // The streamer sees write() fail and returns; the connection is reaped and requests still work.
  for (int i = 0; i < 100 && ts.streams_ended == 0; ++i) std::this_thread::sleep_for(20ms);
  EXPECT_EQ(ts.streams_ended, 1);
  EXPECT_EQ(get(ts.port(), "/ok").status, 200);
}

TEST(HttpMetricsServer, ManyConcurrentClientsAreAllAnswered) {
  TestServer ts;
  constexpr int kThreads = 32, kRequests = 20;
  std::atomic<int> answered{0};
  std::vector<std::thread> clients;
  for (int t = 0; t < kThreads; ++t)
    clients.emplace_back([&, t] {
      for (int i = 0; i < kRequests; ++i) {
        std::string name = std::to_string(t) + "-" + std::to_string(i);
        Reply r = get(ts.port(), "/query?name=" + name + "&x=" + std::to_string(i));
        if (r.status == 200 && r.body == name + "||" + std::to_string(i)) ++answered;
      }
    });
  for (auto& c : clients) c.join();
  EXPECT_EQ(answered, kThreads * kRequests);
  EXPECT_EQ(ts.registry.counter("test_requests_total", "Requests.", {{"path", "/query"}}).value(),
            kThreads * kRequests);
}

TEST(HttpMetricsServer, BeyondMaxConnectionsAnswers503) {
  HttpServerParams params;
  params.max_connections = 1;
  TestServer ts(params);
  int holder = connect_to(ts.port());
  ASSERT_GE(holder, 0);
  send_text(holder, "GET /forever HTTP/1.1\r\n\r\n");
  char buf[256];
  ASSERT_GT(::recv(holder, buf, sizeof buf, 0), 0);
  Reply busy = get(ts.port(), "/ok");
  EXPECT_EQ(busy.status, 503);
  ::close(holder);
  // Once the stream's connection is gone the slot is free again.
  int status = 0;
  for (int i = 0; i < 50 && status != 200; ++i) {
    std::this_thread::sleep_for(50ms);
    status = get(ts.port(), "/ok").status;
  }
  EXPECT_EQ(status, 200);
}

TEST(HttpMetricsServer, SlowClientsTimeOut) {
  HttpServerParams params;
  params.read_timeout_ms = 200;
  TestServer ts(params);
  auto t0 = std::chrono::steady_clock::now();
  int fd = connect_to(ts.port());
  ASSERT_GE(fd, 0);
  send_text(fd, "GET /ok HT");  // and then nothing
  Reply r = parse_reply(read_all(fd));
  ::close(fd);
  EXPECT_EQ(r.status, 408);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 3s);
  // A body that stops halfway also times out.
  r = round_trip(ts.port(), "POST /echo HTTP/1.1\r\nContent-Length: 10\r\n\r\nabc");
  EXPECT_EQ(r.status, 408);
  EXPECT_EQ(get(ts.port(), "/ok").status, 200);
}

TEST(HttpMetricsServer, AddressInUseOrBadIsAnErrorNamingIt) {
  TestServer ts;
  HttpServerParams params;
  params.address = "127.0.0.1:" + std::to_string(ts.port());
  auto second = HttpServer::start(params, [](const HttpRequest&) { return HttpResponse{}; });
  ASSERT_FALSE(second.ok());
  EXPECT_NE(second.message().find(params.address), std::string::npos) << second.message();
  EXPECT_NE(second.message().find("in use"), std::string::npos) << second.message();

  for (const char* bad : {"nonsense", "127.0.0.1:99999", "999.1.1.1:80", "host.example:80", "127.0.0.1:"}) {
    params.address = bad;
    auto r = HttpServer::start(params, [](const HttpRequest&) { return HttpResponse{}; });
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_NE(r.message().find(bad), std::string::npos) << r.message();
  }
  params.address = "localhost:0";
  auto local = HttpServer::start(params, [](const HttpRequest&) { return HttpResponse{}; });
  ASSERT_TRUE(local.ok()) << local.message();
  EXPECT_EQ(get((*local)->port(), "/").status, 200);
  EXPECT_FALSE(HttpServer::start({}, nullptr).ok());
}

}  // namespace
}  // namespace hvs::server
