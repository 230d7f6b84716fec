#include "server/http_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <list>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

namespace hvs::server {

const char* reason_phrase(int status) {
  switch (status) {
    case 100: return "Continue";
    case 200: return "OK";
    case 201: return "Created";
    case 202: return "Accepted";
    case 204: return "No Content";
    case 301: return "Moved Permanently";
    case 302: return "Found";
    case 304: return "Not Modified";
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 403: return "Forbidden";
    case 404: return "Not Found";
    case 405: return "Method Not Allowed";
    case 408: return "Request Timeout";
    case 409: return "Conflict";
    case 411: return "Length Required";
    case 413: return "Content Too Large";
    case 415: return "Unsupported Media Type";
    case 422: return "Unprocessable Content";
    case 429: return "Too Many Requests";
    case 431: return "Request Header Fields Too Large";
    case 500: return "Internal Server Error";
    case 501: return "Not Implemented";
    case 503: return "Service Unavailable";
    case 505: return "HTTP Version Not Supported";
    default: return "Unknown";
  }
}

namespace {

using Clock = std::chrono::steady_clock;

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

/// Form decoding: '+' is a space, %XX a byte; a malformed escape stays as written.
std::string form_decode(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+') {
      out += ' ';
    } else if (s[i] == '%' && i + 2 < s.size() && hex_value(s[i + 1]) >= 0 && hex_value(s[i + 2]) >= 0) {
      out += static_cast<char>(hex_value(s[i + 1]) * 16 + hex_value(s[i + 2]));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

bool is_tchar(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || std::strchr("!#$%&'*+-.^_`|~", c) != nullptr;
}
bool is_token(const std::string& s) { return !s.empty() && std::all_of(s.begin(), s.end(), is_tchar); }
std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}
bool has_crlf(const std::string& s) { return s.find_first_of("\r\n") != std::string::npos; }

bool send_all(int fd, const char* data, std::size_t size) {
  while (size > 0) {
    ssize_t n = ::send(fd, data, size, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}
bool send_all(int fd, const std::string& s) { return send_all(fd, s.data(), s.size()); }

std::string endpoint_text(const sockaddr_storage& ss) {
  char host[INET6_ADDRSTRLEN] = {};
  if (ss.ss_family == AF_INET6) {
    const auto& a = reinterpret_cast<const sockaddr_in6&>(ss);
    inet_ntop(AF_INET6, &a.sin6_addr, host, sizeof host);
    return "[" + std::string(host) + "]:" + std::to_string(ntohs(a.sin6_port));
  }
  const auto& a = reinterpret_cast<const sockaddr_in&>(ss);
  inet_ntop(AF_INET, &a.sin_addr, host, sizeof host);
  return std::string(host) + ":" + std::to_string(ntohs(a.sin_port));
}

/// "host:port" -> socket address; see HttpServerParams::address for the accepted hosts.
Result<sockaddr_storage> parse_address(const std::string& address) {
  const Error bad{"http server: bad address '" + address + "' (expected host:port, e.g. 127.0.0.1:9100)"};
  std::size_t colon = address.rfind(':');
  if (colon == std::string::npos) return bad;
  std::string host = address.substr(0, colon), port_text = address.substr(colon + 1);
  if (port_text.empty() || port_text.size() > 5 ||
      !std::all_of(port_text.begin(), port_text.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return bad;
  int port = std::stoi(port_text);
  if (port > 65535) return bad;
  sockaddr_storage ss{};
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    auto& a = reinterpret_cast<sockaddr_in6&>(ss);
    a.sin6_family = AF_INET6;
    a.sin6_port = htons(static_cast<uint16_t>(port));
    if (inet_pton(AF_INET6, host.substr(1, host.size() - 2).c_str(), &a.sin6_addr) != 1) return bad;
    return ss;
  }
  auto& a = reinterpret_cast<sockaddr_in&>(ss);
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  if (host.empty() || host == "*") host = "0.0.0.0";
  if (host == "localhost") host = "127.0.0.1";
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1) return bad;
  return ss;
}

/// What reading a request gave: a request, an error status to answer with, or nothing (just close).
struct ReadOutcome {
  int status = 0;  ///< 0: `request` is complete; >0: answer with this status; <0: close silently
  std::string message;
};

enum class Recv { data, eof, timeout, stop };

}  // namespace

std::string query_param(const HttpRequest& request, const std::string& key) {
  const std::string& q = request.query;
  std::size_t start = 0;
  while (start <= q.size()) {
    std::size_t end = q.find('&', start);
    if (end == std::string::npos) end = q.size();
    std::string pair = q.substr(start, end - start);
    std::size_t eq = pair.find('=');
    if (form_decode(pair.substr(0, eq)) == key)
      return eq == std::string::npos ? std::string() : form_decode(pair.substr(eq + 1));
    start = end + 1;
  }
  return {};
}

struct HttpServer::Impl {
  struct Conn {
    int fd = -1;
    std::string remote;
    std::thread thread;
    std::atomic<bool> done{false};
  };

  HttpServerParams params;
  Handler handler;
  int listen_fd = -1;
  int wake_r = -1, wake_w = -1;  // a byte in this pipe wakes every poll(): the server is stopping
  int port = 0;
  std::string address;
  std::atomic<bool> stopping{false};
  std::mutex stop_mutex;
  bool stopped = false;
  std::thread acceptor;
  std::list<std::unique_ptr<Conn>> conns;  // touched by the acceptor only, then by stop() after joining it

  ~Impl() {
    for (int fd : {listen_fd, wake_r, wake_w})
      if (fd >= 0) ::close(fd);
  }

  /// Waits until `fd` is readable, the deadline passes or the server stops; then reads what is there.
  Recv recv_some(int fd, std::string& buf, Clock::time_point deadline) const {
    for (;;) {
      auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) return Recv::timeout;
      pollfd p[2] = {{fd, POLLIN, 0}, {wake_r, POLLIN, 0}};
      int r = ::poll(p, 2, static_cast<int>(std::min<long long>(left, 1 << 30)));
      if (r < 0 && errno == EINTR) continue;
      if (r < 0 || (p[1].revents & POLLIN) || stopping) return Recv::stop;
      if (r == 0) continue;  // re-check the deadline
      char chunk[64 * 1024];
      ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
      if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
      if (n <= 0) return Recv::eof;
      buf.append(chunk, static_cast<std::size_t>(n));
      return Recv::data;
    }
  }

  ReadOutcome read_request(int fd, HttpRequest& req) const {
    // 1. The head: request line and headers, up to the first empty line, within the time limit.
    std::string buf;
    const auto head_deadline = Clock::now() + std::chrono::milliseconds(params.read_timeout_ms);
    std::size_t head_end = 0, body_start = 0;
    for (;;) {
      buf.erase(0, std::min(buf.find_first_not_of("\r\n"), buf.size()));  // RFC 9112 2.2: skip blank lines
      std::size_t crlf = buf.find("\r\n\r\n"), lf = buf.find("\n\n");
      if (crlf != std::string::npos && (lf == std::string::npos || crlf + 1 < lf)) {
        head_end = crlf, body_start = crlf + 4;
        break;
      }
      if (lf != std::string::npos) {
        head_end = lf, body_start = lf + 2;
        break;
      }
      if (buf.size() > params.max_header_bytes) return {431, "request head over the size limit"};
      Recv r = recv_some(fd, buf, head_deadline);
      if (r == Recv::stop || (r == Recv::eof && buf.empty())) return {-1, ""};
      if (r == Recv::eof) return {400, "incomplete request head"};
      if (r == Recv::timeout) return {408, "request head not received in time"};
    }
    if (head_end > params.max_header_bytes) return {431, "request head over the size limit"};

    // 2. Request line: METHOD SP request-target SP HTTP-version (RFC 9112 3).
    std::vector<std::string> lines;
    for (std::size_t pos = 0; pos <= head_end;) {
      std::size_t nl = buf.find('\n', pos);
      if (nl == std::string::npos || nl > head_end) nl = head_end;
      std::string line = buf.substr(pos, nl - pos);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      lines.push_back(std::move(line));
      pos = nl + 1;
    }
    const std::string& rl = lines[0];
    std::size_t sp1 = rl.find(' '), sp2 = sp1 == std::string::npos ? sp1 : rl.find(' ', sp1 + 1);
    if (sp2 == std::string::npos || rl.find(' ', sp2 + 1) != std::string::npos)
      return {400, "malformed request line"};
    req.method = rl.substr(0, sp1);
    std::string target = rl.substr(sp1 + 1, sp2 - sp1 - 1);
    req.version = rl.substr(sp2 + 1);
    if (!is_token(req.method)) return {400, "malformed method"};
    if (target.empty() || std::any_of(target.begin(), target.end(), [](char c) {
          return static_cast<unsigned char>(c) <= 0x20 || c == 0x7f;
        }))
      return {400, "malformed request target"};
    if (std::size_t scheme = target.find("://"); target[0] != '/' && scheme != std::string::npos) {
      std::size_t slash = target.find('/', scheme + 3);  // absolute-form: keep the path
      target = slash == std::string::npos ? "/" : target.substr(slash);
    } else if (target[0] != '/' && target != "*") {
      return {400, "malformed request target"};
    }
    target = target.substr(0, target.find('#'));
    std::size_t qm = target.find('?');
    req.path = target.substr(0, qm);
    req.query = qm == std::string::npos ? "" : target.substr(qm + 1);
    const std::string& v = req.version;
    if (v.size() != 8 || v.compare(0, 5, "HTTP/") != 0 || !std::isdigit(static_cast<unsigned char>(v[5])) ||
        v[6] != '.' || !std::isdigit(static_cast<unsigned char>(v[7])))
      return {400, "malformed HTTP version"};
    if (v != "HTTP/1.1" && v != "HTTP/1.0") return {505, "only HTTP/1.0 and HTTP/1.1 are served"};

    // 3. Header fields: name ":" OWS value OWS (RFC 9112 5); no obsolete line folding.
    std::vector<std::string> lengths;
    for (std::size_t i = 1; i < lines.size(); ++i) {
      const std::string& line = lines[i];
      std::size_t colon = line.find(':');
      if (colon == std::string::npos) return {400, "malformed header line"};
      std::string name = line.substr(0, colon);
      if (!is_token(name)) return {400, "malformed header name"};
      std::size_t b = line.find_first_not_of(" \t", colon + 1), e = line.find_last_not_of(" \t");
      std::string value = b == std::string::npos ? "" : line.substr(b, e - b + 1);
      if (std::any_of(value.begin(), value.end(), [](char c) { return c == '\0' || c == '\r'; }))
        return {400, "malformed header value"};
      name = lower(std::move(name));
      if (name == "content-length") lengths.push_back(value);
      auto [it, fresh] = req.headers.emplace(name, value);
      if (!fresh) it->second += ", " + value;
    }

    // 4. The body: exactly Content-Length bytes (no chunked transfer coding).
    if (req.headers.count("transfer-encoding")) return {501, "Transfer-Encoding is not supported"};
    std::size_t length = 0;
    for (const std::string& text : lengths) {
      if (text.empty() || !std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; }))
        return {400, "malformed Content-Length"};
      if (text.size() > 18 || std::stoull(text) > params.max_body_bytes)
        return {413, "body over the size limit of " + std::to_string(params.max_body_bytes) + " bytes"};
      if (text != lengths[0] && std::stoull(text) != std::stoull(lengths[0]))
        return {400, "conflicting Content-Length headers"};
      length = std::stoull(text);
    }
    req.body = buf.substr(body_start, length);  // bytes past the body (pipelining) are not served
    buf.clear();
    if (req.body.size() < length && lower(req.headers["expect"]) == "100-continue")
      send_all(fd, "HTTP/1.1 100 Continue\r\n\r\n");
    req.headers.erase("expect");
    while (req.body.size() < length) {
      Recv r = recv_some(fd, req.body, Clock::now() + std::chrono::milliseconds(params.read_timeout_ms));
      if (r == Recv::stop) return {-1, ""};
      if (r == Recv::eof) return {400, "incomplete body"};
      if (r == Recv::timeout) return {408, "body not received in time"};
    }
    req.body.resize(length);
    return {};
  }

  static std::string head_text(const HttpResponse& res, bool with_length) {
    std::string head = "HTTP/1.1 " + std::to_string(res.status) + " " + reason_phrase(res.status) + "\r\n";
    if (!has_crlf(res.content_type)) head += "Content-Type: " + res.content_type + "\r\n";
    if (with_length) head += "Content-Length: " + std::to_string(res.body.size()) + "\r\n";
    head += "Connection: close\r\n";
    for (const auto& [name, value] : res.headers) {
      std::string key = lower(name);
      if (!is_token(name) || has_crlf(value) || key == "content-length" || key == "connection" ||
          key == "content-type" || key == "transfer-encoding")
        continue;
      head += name + ": " + value + "\r\n";
    }
    return head + "\r\n";
  }

  static HttpResponse error_response(int status, const std::string& message) {
    HttpResponse res;
    res.status = status;
    res.body = std::to_string(status) + " " + reason_phrase(status) + ": " + message + "\n";
    return res;
  }

  /// One request, one response, on the connection's own thread.
  void serve(int fd, const std::string& remote) const {
    HttpRequest req;
    req.remote = remote;
    ReadOutcome in = read_request(fd, req);
    if (in.status < 0) return;
    HttpResponse res;
    if (in.status > 0) {
      res = error_response(in.status, in.message);
    } else {
      try {
        res = handler(req);
      } catch (const std::exception& e) {
        res = error_response(500, std::string("handler failed: ") + e.what());
      } catch (...) {
        res = error_response(500, "handler failed");
      }
      if (res.stream && !res.streamer) res = error_response(500, "streaming response without a streamer");
      if (res.status < 100 || res.status > 999) res = error_response(500, "handler gave a bad status code");
    }
    if (!res.stream) {
      std::string out = head_text(res, true);
      if (req.method != "HEAD") out += res.body;
      send_all(fd, out);
      return;
    }
    if (res.headers.find("Cache-Control") == res.headers.end()) res.headers["Cache-Control"] = "no-cache";
    bool alive = send_all(fd, head_text(res, false));
    ChunkWriter write = [&](const std::string& chunk) {
      if (!alive || stopping) return false;
      pollfd p{fd, POLLRDHUP, 0};  // the peer closing is seen before the next send fails
      if (::poll(&p, 1, 0) > 0 && (p.revents & (POLLRDHUP | POLLHUP | POLLERR))) alive = false;
      alive = alive && send_all(fd, chunk);
      return alive && !stopping;
    };
    if (!alive || req.method == "HEAD") return;
    try {
      res.streamer(write);
    } catch (...) {  // the head is out: all that is left is to close the connection
    }
  }

  /// Half-closes and reads what the peer still sends, so that closing does not reset the connection
  /// (which could discard the response before the peer reads it).
  void linger_close(int fd) const {
    ::shutdown(fd, SHUT_WR);
    std::string sink;
    const auto deadline = Clock::now() + std::chrono::milliseconds(std::min(params.read_timeout_ms, 1000));
    for (std::size_t total = 0; total < (1u << 20);) {
      if (recv_some(fd, sink, deadline) != Recv::data) break;
      total += sink.size();
      sink.clear();
    }
  }

  void run_connection(Conn& conn) {
    try {
      serve(conn.fd, conn.remote);
    } catch (...) {  // bad_alloc and the like: drop this connection, keep serving the others
    }
    linger_close(conn.fd);
    conn.done = true;
  }

  void reap(bool all) {
    for (auto it = conns.begin(); it != conns.end();) {
      if (!all && !(*it)->done) {
        ++it;
        continue;
      }
      if ((*it)->thread.joinable()) (*it)->thread.join();
      ::close((*it)->fd);
      it = conns.erase(it);
    }
  }

  void reject_busy(int fd) const {
    char sink[4096];
    while (::recv(fd, sink, sizeof sink, MSG_DONTWAIT) > 0) {
    }
    std::string out = head_text(error_response(503, "too many connections"), true) +
                      error_response(503, "too many connections").body;
    ::send(fd, out.data(), out.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    ::shutdown(fd, SHUT_WR);
    ::close(fd);
  }

  void accept_loop() {
    while (!stopping) {
      pollfd p[2] = {{listen_fd, POLLIN, 0}, {wake_r, POLLIN, 0}};
      int r = ::poll(p, 2, 1000);
      if (r < 0 && errno != EINTR) break;
      reap(false);
      if (r <= 0 || (p[1].revents & POLLIN) || stopping) continue;
      sockaddr_storage peer{};
      socklen_t peer_len = sizeof peer;
      int fd = ::accept4(listen_fd, reinterpret_cast<sockaddr*>(&peer), &peer_len, SOCK_CLOEXEC);
      if (fd < 0) {
        if (errno == EMFILE || errno == ENFILE || errno == ENOBUFS || errno == ENOMEM)
          std::this_thread::sleep_for(std::chrono::milliseconds(10));
        continue;
      }
      if (conns.size() >= static_cast<std::size_t>(std::max(params.max_connections, 1))) {
        reject_busy(fd);
        continue;
      }
      timeval tv{params.read_timeout_ms / 1000, (params.read_timeout_ms % 1000) * 1000};
      ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);  // a peer that stops reading
      auto conn = std::make_unique<Conn>();
      conn->fd = fd;
      conn->remote = endpoint_text(peer);
      try {
        Conn& c = *conn;
        conns.push_back(std::move(conn));
        c.thread = std::thread([this, &c] { run_connection(c); });
      } catch (const std::system_error&) {  // no thread to be had: close, as if busy
        conns.back()->done = true;
      }
    }
  }
};

HttpServer::HttpServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
HttpServer::~HttpServer() { stop(); }
int HttpServer::port() const { return impl_->port; }
std::string HttpServer::address() const { return impl_->address; }
bool HttpServer::stopping() const { return impl_->stopping; }

Result<std::unique_ptr<HttpServer>> HttpServer::start(const HttpServerParams& params, Handler handler) {
  const std::string where = "http server on " + params.address + ": ";
  if (!handler) return Error{where + "no handler"};
  if (params.max_connections < 1 || params.read_timeout_ms < 1 || params.max_header_bytes < 64)
    return Error{where + "max_connections, read_timeout_ms must be >= 1 and max_header_bytes >= 64"};
  Result<sockaddr_storage> addr = parse_address(params.address);
  if (!addr) return addr.error();
  auto impl = std::make_unique<Impl>();
  impl->params = params;
  impl->handler = std::move(handler);
  const sockaddr_storage& ss = *addr;
  socklen_t len = ss.ss_family == AF_INET6 ? sizeof(sockaddr_in6) : sizeof(sockaddr_in);
  impl->listen_fd = ::socket(ss.ss_family, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (impl->listen_fd < 0) return Error{where + "cannot create socket: " + std::strerror(errno)};
  int one = 1;
  ::setsockopt(impl->listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(impl->listen_fd, reinterpret_cast<const sockaddr*>(&ss), len) != 0)
    return Error{where + "cannot bind: " + std::strerror(errno)};
  if (::listen(impl->listen_fd, SOMAXCONN) != 0)
    return Error{where + "cannot listen: " + std::strerror(errno)};
  sockaddr_storage bound{};
  socklen_t bound_len = sizeof bound;
  ::getsockname(impl->listen_fd, reinterpret_cast<sockaddr*>(&bound), &bound_len);
  impl->address = endpoint_text(bound);
  impl->port = std::stoi(impl->address.substr(impl->address.rfind(':') + 1));
  int pipe_fds[2];
  if (::pipe2(pipe_fds, O_CLOEXEC | O_NONBLOCK) != 0)
    return Error{where + "cannot create pipe: " + std::strerror(errno)};
  impl->wake_r = pipe_fds[0];
  impl->wake_w = pipe_fds[1];
  Impl* raw = impl.get();
  try {
    impl->acceptor = std::thread([raw] { raw->accept_loop(); });
  } catch (const std::system_error& e) {
    return Error{where + "cannot start a thread: " + e.what()};
  }
  return std::unique_ptr<HttpServer>(new HttpServer(std::move(impl)));
}

void HttpServer::stop() {
  std::lock_guard<std::mutex> lock(impl_->stop_mutex);
  if (impl_->stopped) return;
  impl_->stopping = true;
  char byte = 1;
  while (::write(impl_->wake_w, &byte, 1) < 0 && errno == EINTR) {
  }
  if (impl_->acceptor.joinable()) impl_->acceptor.join();
  ::close(impl_->listen_fd);
  impl_->listen_fd = -1;
  for (auto& conn : impl_->conns) ::shutdown(conn->fd, SHUT_RDWR);  // wakes a blocked send()
  impl_->reap(true);
  impl_->stopped = true;
}

}  // namespace hvs::server
