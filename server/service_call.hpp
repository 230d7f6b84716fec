#pragma once
// Internal to server/service*.cpp: the bookkeeping every RPC handler shares (in-flight count, metrics, the
// access-log line) and small helpers. Not part of the server's interface.
#include <chrono>
#include <nlohmann/json.hpp>
#include <string>

#include "server/service.hpp"

namespace hvs::server {
inline double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }


inline const char* code_name(grpc::StatusCode c) {
  switch (c) {
    case grpc::OK: return "OK";
    case grpc::CANCELLED: return "CANCELLED";
    case grpc::UNKNOWN: return "UNKNOWN";
    case grpc::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case grpc::NOT_FOUND: return "NOT_FOUND";
    case grpc::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case grpc::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case grpc::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::ABORTED: return "ABORTED";
    case grpc::OUT_OF_RANGE: return "OUT_OF_RANGE";
    case grpc::UNIMPLEMENTED: return "UNIMPLEMENTED";
    case grpc::INTERNAL: return "INTERNAL";
    case grpc::UNAVAILABLE: return "UNAVAILABLE";
    case grpc::DATA_LOSS: return "DATA_LOSS";
    case grpc::UNAUTHENTICATED: return "UNAUTHENTICATED";
    default: return "UNKNOWN";
  }
}

inline grpc::Status problem_status(const WireProblem& p) { return {to_grpc(p.code), p.text()}; }

inline std::string metadata(const grpc::ServerContext* ctx, const std::string& key) {
  auto it = ctx->client_metadata().find(key);
  if (it == ctx->client_metadata().end()) return {};
  return std::string(it->second.data(), it->second.size());
}

/// Bookkeeping of one RPC: in-flight count, metrics and the access-log line, written when it ends.
struct VerifierService::Call {
  using json = nlohmann::json;
  VerifierService& s;
  grpc::ServerContext* ctx;
  const char* method;
  Clock::time_point t0 = Clock::now();
  json extra = json::object();
  std::string peer;
  Call(VerifierService& service, grpc::ServerContext* c, const char* m)
      : s(service), ctx(c), method(m), peer(c->peer()) {
    ++s.in_flight_;
  }
  grpc::Status done(grpc::Status st) {
    const double dt = since(t0);
    const char* code = code_name(st.error_code());
    s.metrics_.counter("hvs_rpc_requests_total", "RPCs handled, by method and status code",
                       {{"method", method}, {"code", code}})
        .inc();
    s.metrics_.histogram("hvs_rpc_latency_seconds", "RPC latency in the server, by method", {{"method", method}})
        .observe(dt);
    if (s.log_) {
      json j = {{"time", utc_timestamp()}, {"method", method}, {"code", code}, {"seconds", dt}, {"peer", peer}};
      const std::string rid = metadata(ctx, "x-request-id");
      if (!rid.empty()) j["x_request_id"] = rid;
      for (auto& [k, v] : extra.items()) j[k] = v;
      if (!st.ok()) j["error"] = st.error_message();
      s.log_->write(j.dump(-1, ' ', false, json::error_handler_t::replace));
    }
    --s.in_flight_;
    return st;
  }
};

}  // namespace hvs::server
