// The HTTP side under a flood of idle connections: hvs's own server (server/http_server.hpp) against
// cpp-httplib 0.11.4 (Debian 12's libcpp-httplib-dev, the maintained library issue 17 asks about), each with 8
// connection slots and a 2 s read timeout. K idle connections are opened (connected, nothing sent), then a
// client asks for /ok; then the idle ones close and the time until /ok answers 200 again is measured.
//
//   build/bench/bench_http_flood [K]     (default K = 64)
//
// What it shows (bench/README.md, server/README.md): whether a client beyond the slots is told 503 at once or
// waits behind the idle connections for their read timeouts, and how long the port takes to recover.
#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "server/http_server.hpp"

namespace {

using Clock = std::chrono::steady_clock;
constexpr int kSlots = 8;
constexpr int kReadTimeoutS = 2;

int connect_to(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

/// GET /ok on a fresh connection: the status (0 = no answer within 30 s) and the seconds it took.
std::pair<int, double> get_ok(int port) {
  const auto t0 = Clock::now();
  const int fd = connect_to(port);
  if (fd < 0) return {0, 0};
  timeval tv{30, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  const std::string req = "GET /ok HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n";
  (void)!write(fd, req.data(), req.size());
  char buf[512];
  const ssize_t n = read(fd, buf, sizeof buf - 1);
  close(fd);
  int status = 0;
  if (n > 12) {
    buf[n] = 0;
    std::sscanf(buf, "HTTP/1.%*d %d", &status);
  }
  return {status, std::chrono::duration<double>(Clock::now() - t0).count()};
}

void flood(const char* name, int port, int idle) {
  std::vector<int> fds;
  for (int i = 0; i < idle; ++i)
    if (int fd = connect_to(port); fd >= 0) fds.push_back(fd);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const auto [status, seconds] = get_ok(port);
  for (int fd : fds) close(fd);
  const auto t0 = Clock::now();
  int after = 0;
  while (after != 200 && Clock::now() - t0 < std::chrono::seconds(60)) after = get_ok(port).first;
  const double recover = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("%-28s %4d idle: /ok answered %3d after %6.3f s; after the idle ones closed, 200 again in %6.3f s\n",
              name, static_cast<int>(fds.size()), status, seconds, recover);
}

}  // namespace

int main(int argc, char** argv) {
  const int idle = argc > 1 ? std::atoi(argv[1]) : 64;
  {
    hvs::server::HttpServerParams p;
    p.max_connections = kSlots;
    p.read_timeout_ms = kReadTimeoutS * 1000;
    auto s = hvs::server::HttpServer::start(p, [](const hvs::server::HttpRequest&) {
      hvs::server::HttpResponse r;
      r.body = "ok";
      return r;
    });
    if (!s) return std::fprintf(stderr, "%s\n", s.message().c_str()), 1;
    flood("hvs HttpServer", (*s)->port(), idle);
  }
  {
    httplib::Server svr;
    svr.new_task_queue = [] { return new httplib::ThreadPool(kSlots); };
    svr.set_read_timeout(kReadTimeoutS, 0);
    svr.set_write_timeout(kReadTimeoutS, 0);
    svr.Get("/ok", [](const httplib::Request&, httplib::Response& res) { res.set_content("ok", "text/plain"); });
    const int port = svr.bind_to_any_port("127.0.0.1");
    std::thread t([&] { svr.listen_after_bind(); });
    while (!svr.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    flood("cpp-httplib 0.11.4", port, idle);
    svr.stop();
    t.join();
  }
  return 0;
}
