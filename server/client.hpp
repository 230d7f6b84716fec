#pragma once
// Client side of the service: channels (plaintext or TLS, a bearer token, round_robin over several servers,
// retries of UNAVAILABLE) and per-call contexts. Used by `hvs client`, the tests and the load generator.
#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "hvs/v1/verifier.grpc.pb.h"

namespace hvs::server {

struct ChannelOptions {
  /// gRPC target: "host:port", "ipv4:127.0.0.1:5001,127.0.0.1:5002" (static list), "dns:///name:port" (every
  /// A record of the name). Calls are spread over the addresses with round_robin.
  std::string target;
  std::string token;        ///< bearer token; empty = none
  std::string tls_ca_pem;   ///< trusted CA (PEM); empty = plaintext
  std::string tls_server_name;  ///< name to check in the server certificate (default: the target's host)
  int max_receive_mb = 64;  ///< responses may carry a scene .glb
  int max_attempts = 5;     ///< gRPC retry policy for UNAVAILABLE (2..5)
};

std::shared_ptr<grpc::Channel> make_channel(const ChannelOptions& options);

/// Sets the deadline, the x-request-id and, on plaintext channels, the authorization metadata (gRPC drops
/// call credentials on insecure channels, so the token is added by hand there).
void prepare_context(grpc::ClientContext& ctx, const ChannelOptions& options, double deadline_s,
                     const std::string& request_id = "");

}  // namespace hvs::server
