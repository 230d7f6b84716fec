#pragma once
// `hvs serve` and `hvs client`: the network service and its command-line client. Exit codes as app/commands.hpp.
#include <string>
#include <vector>

namespace hvs::server {

struct ServeCommandArgs {
  std::string listen = "127.0.0.1:50051";  ///< host:port; port 0 = any free port (see port_file)
  std::string models;                      ///< folder of obj_XXXXXX.{ply,glb,gltf} (uploads land here too)
  std::string token_file;                  ///< bearer token (first line); empty = no token
  std::string tls_cert, tls_key;           ///< PEM files: serve TLS instead of plaintext
  std::string tls_client_ca;               ///< PEM: require client certificates signed by it (mTLS)
  std::string metrics;                     ///< host:port of the Prometheus /metrics endpoint; empty = none
  std::string access_log = "-";            ///< JSON lines, one per RPC: "-" = stderr, "" = none, else a file
  std::string port_file;                   ///< write the bound gRPC port here once serving
  std::string backend = "gpu";             ///< gpu | cpu
  std::string device;                      ///< Vulkan device name substring
  int queue = 64;                          ///< SchedulerParams::queue_capacity
  double batch_wait_ms = 2;                ///< SchedulerParams::batch_wait_s, in ms
  int max_hypotheses = 1024;               ///< RequestLimits::max_hypotheses
  long long max_pixels = 2048LL * 1536;    ///< RequestLimits::max_pixels
  int max_message_mb = 64;                 ///< receive limit per message [MiB] (a 1080p RGB-D frame is ~10 MB)
  double max_connection_age_s = 300;       ///< clients reconnect (and rebalance) after this [s]; 0 = never
  double drain_timeout_s = 30;             ///< SIGTERM: in-flight calls get this long to finish [s]
  std::string web;                         ///< host:port of the operator's web view; empty = off
  std::string web_port_file;               ///< write the bound web port here once serving
  std::string web_dir;                     ///< the page's files; empty = the source tree's server/web
  std::string three_dir;                   ///< three.js; empty = the source tree's .cache/node/node_modules/three
};

struct ClientCommandArgs {
  std::string action;                      ///< verify | stream | score | upload | models
  std::string server;                      ///< gRPC target: host:port, ipv4:a:p,b:q, dns:///name:port
  std::string token_file;
  std::string tls_ca;                      ///< PEM: connect with TLS, trusting this CA
  std::string tls_server_name;             ///< override the name checked in the server certificate
  std::string dataset, hypotheses, out, report;
  int scene = -1, im_id = -1;
  std::string search = "exhaustive", support = "none";
  double clutter_weight = 0;
  int pixel_stride = 1;
  double deadline_s = 120;                 ///< per call [s]
  int repeat = 1;                          ///< stream: send the images this many times
  double fps = 0;                          ///< stream: frames per second; 0 = as fast as possible
  std::string model_file, class_id;        ///< upload
  bool depth_png = false;                  ///< send depth as 16-bit PNG (0.1 mm) instead of raw float
  bool progress = true;
};

int run_serve(const ServeCommandArgs& args);
int run_client(const ClientCommandArgs& args);

}  // namespace hvs::server
