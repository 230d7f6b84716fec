#include "server/client.hpp"

#include <algorithm>
#include <chrono>
#include <string>

namespace hvs::server {

std::shared_ptr<grpc::Channel> make_channel(const ChannelOptions& o) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(o.max_receive_mb << 20);
  args.SetMaxSendMessageSize(-1);
  const int attempts = std::clamp(o.max_attempts, 2, 5);
  args.SetServiceConfigJSON(
      R"({"loadBalancingConfig":[{"round_robin":{}}],"methodConfig":[{"name":[{"service":"hvs.v1.HypothesisVerifier"}],)"
      R"("retryPolicy":{"maxAttempts":)" +
      std::to_string(attempts) +
      R"(,"initialBackoff":"0.05s","maxBackoff":"0.5s","backoffMultiplier":2,"retryableStatusCodes":["UNAVAILABLE"]}}]})");
  args.SetInt(GRPC_ARG_ENABLE_RETRIES, 1);
  std::shared_ptr<grpc::ChannelCredentials> creds;
  if (!o.tls_ca_pem.empty()) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = o.tls_ca_pem;
    creds = grpc::SslCredentials(ssl);
    if (!o.token.empty())
      creds = grpc::CompositeChannelCredentials(creds, grpc::AccessTokenCredentials(o.token));
    if (!o.tls_server_name.empty()) args.SetSslTargetNameOverride(o.tls_server_name);
  } else {
    creds = grpc::InsecureChannelCredentials();
  }
  return grpc::CreateCustomChannel(o.target, creds, args);
}

void prepare_context(grpc::ClientContext& ctx, const ChannelOptions& o, double deadline_s,
                     const std::string& request_id) {
  if (deadline_s > 0)
    ctx.set_deadline(std::chrono::system_clock::now() +
                     std::chrono::milliseconds(static_cast<long long>(deadline_s * 1000)));
  if (!request_id.empty()) ctx.AddMetadata("x-request-id", request_id);
  if (o.tls_ca_pem.empty() && !o.token.empty()) ctx.AddMetadata("authorization", "Bearer " + o.token);
}

}  // namespace hvs::server
