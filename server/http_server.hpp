#pragma once
// A small HTTP/1.1 server on POSIX sockets: one accept thread, one thread per connection, one request per
// connection (every response carries `Connection: close`). Serves the Prometheus metrics port and, through
// streaming responses, server-sent events.
#include <cstddef>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include "core/result.hpp"

namespace hvs::server {

/// One parsed request. Header names are lowercased; repeated headers are joined with ", ".
struct HttpRequest {
  std::string method;                          ///< as sent, e.g. "GET" (case-sensitive per RFC 9110)
  std::string path;                            ///< request target up to '?', not percent-decoded
  std::string query;                           ///< raw text after '?', "" when none
  std::string version;                         ///< "HTTP/1.0" or "HTTP/1.1"
  std::map<std::string, std::string> headers;  ///< lowercased name -> value (surrounding spaces trimmed)
  std::string body;                            ///< exactly Content-Length bytes
  std::string remote;                          ///< peer "ip:port"
};

/// Value of `key` in the request's query string, percent- and '+'-decoded; "" when absent (first one wins).
std::string query_param(const HttpRequest& request, const std::string& key);

/// Sends one chunk to the peer; false once the peer has gone or the server is stopping.
/// write("") sends nothing: it only asks whether the stream should go on.
using ChunkWriter = std::function<bool(const std::string& chunk)>;
/// Runs on the connection's thread, writing until done or until `write` fails or the server stops;
/// its return value is informational (true: finished normally).
using Streamer = std::function<bool(const ChunkWriter& write)>;

struct HttpResponse {
  int status = 200;
  std::string content_type = "text/plain; charset=utf-8";
  std::map<std::string, std::string> headers;  ///< extra headers; ones with CR/LF are dropped
  std::string body;                            ///< ignored when `stream` is set
  bool stream = false;  ///< send the head without Content-Length, then hand the socket to `streamer`
  Streamer streamer;    ///< required when `stream` is set (else the client gets a 500)
};

/// Reason phrase of a status code ("Not Found"); "Unknown" for codes it does not know.
const char* reason_phrase(int status);

struct HttpServerParams {
  std::string address = "127.0.0.1:0";  ///< host:port; host is an IPv4 address, "localhost", "0.0.0.0",
                                        ///< "*" or "" (all interfaces) or "[ipv6]"; port 0 = any free port
  int max_connections = 64;             ///< connections served at once; the next ones get 503 and close
  std::size_t max_header_bytes = 16 * 1024;        ///< request line + headers [bytes]; beyond it: 431
  std::size_t max_body_bytes = 64 * 1024 * 1024;   ///< Content-Length limit [bytes]; beyond it: 413
  int read_timeout_ms = 10000;  ///< the request head must arrive within this, and the body may not pause
                                ///< longer than this [ms]; also the send timeout; on expiry: 408, close
};

class HttpServer {
 public:
  using Handler = std::function<HttpResponse(const HttpRequest&)>;

  /// Binds and listens, then serves on its own threads. The error names the address (bad, in use, ...).
  /// `handler` runs on connection threads, concurrently; if it throws, the client gets a 500.
  static Result<std::unique_ptr<HttpServer>> start(const HttpServerParams& params, Handler handler);

  ~HttpServer();  ///< calls stop()
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  int port() const;             ///< the port actually bound
  std::string address() const;  ///< "host:port" actually bound, e.g. "127.0.0.1:40123"
  /// Closes the listener, makes stream writes fail, wakes and joins every thread. Idempotent.
  void stop();
  bool stopping() const;  ///< true once stop() began; streamers poll it

 private:
  struct Impl;
  explicit HttpServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace hvs::server
