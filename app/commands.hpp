#pragma once
// The `hvs` subcommands. Each returns the process exit code: 0 all good, 1 some inputs failed
// (reported on stderr, the rest processed), 2 nothing could be done.
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/backend.hpp"

namespace hvs::app {

struct RenderCommandArgs {
  std::string dataset;     ///< BOP dataset root
  std::string hypotheses;  ///< BOP results CSV
  std::string out;         ///< output folder
  std::string renderer = "gpu";  ///< gpu | cpu
  std::string device;      ///< Vulkan device name substring
  bool progress = true;
};

struct VerifyCommandArgs {
  std::string dataset;     ///< BOP dataset root
  std::string hypotheses;  ///< BOP results CSV (the hypotheses)
  std::string out;         ///< results CSV: the accepted hypotheses, score = verification score
  std::string report;      ///< report.json (every hypothesis, evidence, verdicts, timing, errors); empty = none
  std::string overlays;    ///< folder for the overlay and depth-error PNGs; empty = none
  std::string export_glb;  ///< folder for the verified scenes as .glb (app/scene_export.hpp); empty = none
  int scene = -1;          ///< only this scene_id; -1 = all
  int im_id = -1;          ///< only this im_id; -1 = all
  pipeline::Backend backend = pipeline::Backend::Gpu;  ///< Vulkan, or the CPU reference
  std::string device;      ///< Vulkan device name substring
  std::string params;      ///< --params: a settings file (pipeline/params_json.hpp); empty = the defaults
  // The four below override the settings when given; their "unset" values leave the settings' own.
  int pixel_stride = 0;    ///< VerifyParams::pixel_stride: score every n-th pixel; 0 = unset
  /// Scene search (verify/search.hpp): none = independent verdicts; exhaustive (default, the measured best:
  /// exact where cheap, the GA beyond), greedy, ga.
  std::string search;             ///< "" = unset (the settings' search.method, exhaustive by default)
  double clutter_weight = -1;     ///< SceneParams::clutter_weight (use with a support plane); < 0 = unset
  std::string support;           ///< none | estimate | "nx,ny,nz,d" (camera frame, n up, metres); "" = unset
  std::string cascade;           ///< on | off: VerifyParams::cascade.enabled (verify/cascade.hpp); "" = unset
  bool progress = true;
};

struct RecognizeCommandArgs {
  std::string dataset;     ///< BOP dataset root: every image of every scene with a scene_camera.json
  std::string world;       ///< glTF/glb of the fixed surroundings (world frame of cam_R_w2c/cam_t_w2c, else the
                           ///< camera frame); empty = none
  std::string before;      ///< depth PNG of the scene before the objects came (one image); empty = depth_before/
  std::string out;         ///< results CSV: the recognised objects (members of the best scene), BOP19 format
  std::string report;      ///< report.json; empty = none
  std::string overlays;    ///< folder for the overlay PNGs; empty = none
  std::string export_glb;  ///< folder for the recognised scenes as .glb (app/scene_export.hpp); empty = none
  int scene = -1;          ///< only this scene_id; -1 = all
  int im_id = -1;          ///< only this im_id; -1 = all
  pipeline::Backend backend = pipeline::Backend::Gpu;  ///< Vulkan, or the CPU reference
  std::string device;      ///< Vulkan device name substring
  std::string models;      ///< obj_ids to look for, "1,3"; empty = every model of the dataset
  std::string params;      ///< --params: a settings file (pipeline/params_json.hpp); empty = the defaults
  std::string cascade;     ///< on | off: VerifyParams::cascade.enabled (verify/cascade.hpp); "" = unset
  bool progress = true;
};

struct SynthCommandArgs {
  std::string dataset;     ///< BOP dataset root whose scene_gt.json is rendered
  int scene = -1;          ///< only this scene_id; -1 = all
  int im_id = -1;          ///< only this im_id; -1 = all
  bool table = false;      ///< a table top at world z = 0 under the objects (needs cam_R_w2c / cam_t_w2c)
  bool clean = false;      ///< no sensor noise, no holes (for tests)
  /// Also the "before" frame: the same scene without its objects (the empty table), same sensor and seed, into
  /// rgb_before/ and depth_before/ (for change detection, `hvs recognize`).
  bool before = false;
  uint32_t seed = 1;       ///< random seed (combined with scene and image id)
  std::vector<double> light = {-0.35, -0.30, 1.10};  ///< point light position, world frame [m]
};

struct ServeCommandArgs {
  std::string listen = "127.0.0.1:50051";  ///< host:port; port 0 = any free port (see port_file)
  std::string models;                      ///< folder of obj_XXXXXX.{ply,glb,gltf} (uploads land here too)
  std::string params;                      ///< --params: the server's settings (verification and recognition)
  std::string cascade;                     ///< on | off: overrides the settings' verify.cascade.enabled; "" = unset
  std::string token_file;                  ///< bearer token (first line); empty = no token
  std::string tls_cert, tls_key;           ///< PEM files: serve TLS instead of plaintext
  std::string tls_client_ca;               ///< PEM: require client certificates signed by it (mTLS)
  std::string metrics;                     ///< host:port of the Prometheus /metrics endpoint; empty = none
  std::string access_log = "-";            ///< JSON lines, one per RPC: "-" = stderr, "" = none, else a file
  std::string port_file;                   ///< write the bound gRPC port here once serving
  pipeline::Backend backend = pipeline::Backend::Gpu;  ///< Vulkan, or the CPU reference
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
  std::string action;                      ///< verify | stream | score | upload | models | recognize
  std::string server;                      ///< gRPC target: host:port, ipv4:a:p,b:q, dns:///name:port
  std::string token_file;
  std::string tls_ca;                      ///< PEM: connect with TLS, trusting this CA
  std::string tls_server_name;             ///< override the name checked in the server certificate
  std::string dataset, hypotheses, out, report;
  int scene = -1, im_id = -1;
  std::string search = "exhaustive", support = "none";
  double clutter_weight = 0;
  int pixel_stride = 1;
  std::string cascade;                     ///< VerifyOptions.cascade: "" (the server's), on or off
  double deadline_s = 120;                 ///< per call [s]
  int repeat = 1;                          ///< stream: send the images this many times
  double fps = 0;                          ///< stream: frames per second; 0 = as fast as possible
  std::string model_file, class_id;        ///< upload
  std::string before;                      ///< recognize: depth PNG of the scene before (one image); "" = depth_before/
  std::string world_class_id;              ///< recognize: the known world, a model the server has
  std::string models;                      ///< recognize: only these class ids, comma-separated; "" = all
  bool depth_png = false;                  ///< send depth as 16-bit PNG (0.1 mm) instead of raw float
  bool progress = true;
};

/// How `hvs worker` and `hvs site` reach the NATS server (deploy/nats/README.md).
struct QueueCommandArgs {
  std::string nats = "nats://127.0.0.1:4222";  ///< server URL (a hub, or a site's leaf node)
  std::string creds;                       ///< NATS credentials file; empty = none
  std::string token_file;                  ///< file whose first line is the token; empty = none
  std::string user, password_file;         ///< user and a file whose first line is the password
  std::string tls_ca;                      ///< PEM CA: connect with TLS, trusting it
};

struct WorkerCommandArgs {
  QueueCommandArgs queue;
  std::string models;                      ///< folder of obj_XXXXXX.{ply,glb,gltf} (as `hvs serve --models`)
  std::string params;                      ///< --params: the settings (as `hvs serve --params`)
  pipeline::Backend backend = pipeline::Backend::Gpu;
  std::string device;
  int concurrency = 1;                     ///< jobs in flight at once
  std::string metrics;                     ///< host:port of /metrics; empty = none
  std::string metrics_port_file;           ///< write the bound metrics port here
  std::string name;                        ///< this worker in results; empty = host:pid
  double ack_wait_s = 60;                  ///< JobQueueParams::ack_wait_s when the consumer is made
  int max_deliver = 5;                     ///< JobQueueParams::max_deliver when the consumer is made
  int max_hypotheses = 1024;               ///< RequestLimits::max_hypotheses
  long long max_pixels = 2048LL * 1536;    ///< RequestLimits::max_pixels
  std::vector<std::string> edge_sites;     ///< JetStream domains of leaf-node sites whose HVS_EDGE is sourced
};

struct SiteCommandArgs {
  QueueCommandArgs queue;
  std::string site;                        ///< its name: jobs on hvs.jobs.<site>, results on hvs.results.<site>
  std::string dataset, hypotheses;         ///< BOP root; hypotheses CSV (verify), or empty (recognize)
  std::string out, report;                 ///< results CSV (as `hvs verify` / `hvs recognize`), report JSON
  std::string journal;                     ///< results collected so far; empty = <out>.journal
  int scene = -1, im_id = -1;
  std::string search = "exhaustive";       ///< verify: the scene search
  std::string models;                      ///< recognize: only these class ids, comma-separated
  bool depth_png = false;
  double timeout_s = 300;                  ///< give up waiting after this long without a new result [s] (exit 3)
  /// On a leaf node: the hub's JetStream domain. Jobs go to the leaf's own stream HVS_EDGE (made when missing,
  /// subject hvs.edge.<site>), which the hub sources; results are read from the hub's domain. "" = not a leaf.
  std::string hub_domain;
  int repeat = 1;                          ///< send every image this many times, as separate jobs
  bool progress = true;
};

int run_render(const RenderCommandArgs& args);
int run_verify(const VerifyCommandArgs& args);
int run_recognize(const RecognizeCommandArgs& args);
int run_synth(const SynthCommandArgs& args);
int run_devices();
int run_params();  ///< `hvs params`: the default settings as JSON on stdout
int run_serve(const ServeCommandArgs& args);   ///< `hvs serve`: the network service (app/cmd_serve.cpp)
int run_client(const ClientCommandArgs& args); ///< `hvs client`: its command-line client (app/cmd_client.cpp)
int run_worker(const WorkerCommandArgs& args); ///< `hvs worker`: a worker of the sites' queue (app/cmd_worker.cpp)
/// `hvs site`: a capture site's batch through the queue (app/cmd_site.cpp); exit 3 = results still outstanding.
int run_site(const SiteCommandArgs& args);

}  // namespace hvs::app
