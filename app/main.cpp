// hvs: rendering-centric hypothesis verification. The command line is a thin layer over the modules.
#include <CLI/CLI.hpp>

#include <map>

#include "app/commands.hpp"

int main(int argc, char** argv) {
  const CLI::CheckedTransformer kBackends(
      std::map<std::string, hvs::pipeline::Backend>{{"gpu", hvs::pipeline::Backend::Gpu}, {"cpu", hvs::pipeline::Backend::Cpu}});
  CLI::App app{"hvs - rendering-centric hypothesis verification for 3D object recognition"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("hvs ") + HVS_VERSION + " (commit " + HVS_COMMIT + ")");

  hvs::app::RenderCommandArgs render;
  bool no_progress = false;
  auto* r = app.add_subcommand("render", "render every image's hypotheses (depth, colour, depth picture)");
  r->add_option("--dataset", render.dataset, "BOP dataset root")->required();
  r->add_option("--hypotheses", render.hypotheses, "BOP results CSV (scene_id,im_id,obj_id,score,R,t,time)")->required();
  r->add_option("--out", render.out, "output folder")->required();
  r->add_option("--renderer", render.renderer, "gpu (Vulkan) or cpu (reference)")
      ->check(CLI::IsMember({"gpu", "cpu"}));
  r->add_option("--device", render.device, "Vulkan device name (substring); default $HVS_VK_DEVICE or the best");
  r->add_flag("--no-progress", no_progress, "no progress output");

  hvs::app::VerifyCommandArgs verify;
  auto* v = app.add_subcommand("verify", "verify every image's hypotheses: results CSV, report, overlays");
  v->add_option("--dataset", verify.dataset, "BOP dataset root")->required();
  v->add_option("--hypotheses", verify.hypotheses, "BOP results CSV (scene_id,im_id,obj_id,score,R,t,time)")
      ->required();
  v->add_option("--out", verify.out, "results CSV of the accepted hypotheses (BOP19 format)")->required();
  v->add_option("--report", verify.report, "report.json: every hypothesis with its evidence and verdict");
  v->add_option("--overlays", verify.overlays, "folder for the overlay and depth-error PNGs");
  v->add_option("--export-glb", verify.export_glb,
                "folder for each image's verified scene as glTF binary (accepted objects, camera, observed points)");
  v->add_option("--scene", verify.scene, "only this scene_id")->check(CLI::NonNegativeNumber);
  v->add_option("--im-id", verify.im_id, "only this im_id")->check(CLI::NonNegativeNumber);
  v->add_option("--backend", verify.backend, "gpu (Vulkan) or cpu (reference)")->transform(kBackends);
  v->add_option("--device", verify.device, "Vulkan device name (substring); default $HVS_VK_DEVICE or the best");
  v->add_option("--params", verify.params,
                "settings file (JSON, `hvs params` prints the defaults); the flags below override it")
      ->check(CLI::ExistingFile);
  v->add_option("--pixel-stride", verify.pixel_stride, "score every n-th pixel in u and v (n^2 less work; default 1)")
      ->check(CLI::Range(1, 8));
  v->add_option("--search", verify.search,
                "scene search: exhaustive (default: exact per group where cheap, the GA beyond), greedy, ga, or none "
                "(independent verdicts)")
      ->check(CLI::IsMember({"none", "exhaustive", "greedy", "ga"}));
  v->add_option("--support", verify.support,
                "support plane for the scene search: none (default), estimate (RANSAC on the frame), or nx,ny,nz,d "
                "in the camera frame [m], normal pointing up");
  v->add_option("--clutter-weight", verify.clutter_weight,
                "weight of unexplained observed points near the scene's objects (default 0; the support plane's "
                "points never count)")
      ->check(CLI::Range(0.0, 100.0));
  v->add_option("--cascade", verify.cascade,
                "coarse-to-fine scoring, same verdicts: on (default) or off (every hypothesis at full resolution)")
      ->check(CLI::IsMember({"on", "off"}));
  v->add_flag("--no-progress", no_progress, "no progress output");

  hvs::app::RecognizeCommandArgs recognize;
  auto* g = app.add_subcommand("recognize",
                               "find the dataset's objects without hypotheses: segments, ICP/PPF candidates, scene "
                               "search; results CSV, report, overlays");
  g->add_option("--dataset", recognize.dataset, "BOP dataset root (its models/ are looked for)")->required();
  g->add_option("--world", recognize.world,
                "glTF/glb of the fixed surroundings: world frame of scene_camera.json's cam_R_w2c/cam_t_w2c when "
                "present, else the camera frame");
  g->add_option("--before", recognize.before,
                "depth PNG of the scene before the objects came (same size and depth_scale; one image); default: "
                "the scene's depth_before/ when present");
  g->add_option("--out", recognize.out, "results CSV of the recognised objects (BOP19 format)")->required();
  g->add_option("--report", recognize.report, "report.json: segments, candidates, verification, scene per image");
  g->add_option("--overlays", recognize.overlays, "folder for the overlay PNGs (segments and recognised objects)");
  g->add_option("--export-glb", recognize.export_glb,
                "folder for each image's recognised scene as glTF binary (objects, camera, observed points)");
  g->add_option("--scene", recognize.scene, "only this scene_id")->check(CLI::NonNegativeNumber);
  g->add_option("--im-id", recognize.im_id, "only this im_id")->check(CLI::NonNegativeNumber);
  g->add_option("--backend", recognize.backend, "gpu (Vulkan) or cpu (reference)")->transform(kBackends);
  g->add_option("--device", recognize.device, "Vulkan device name (substring); default $HVS_VK_DEVICE or the best");
  g->add_option("--models", recognize.models, "only these obj_ids, comma-separated (default: every model)");
  g->add_option("--params", recognize.params, "settings file (JSON, `hvs params` prints the defaults)")
      ->check(CLI::ExistingFile);
  g->add_option("--cascade", recognize.cascade, "coarse-to-fine verification, same verdicts: on (default) or off")
      ->check(CLI::IsMember({"on", "off"}));
  g->add_flag("--no-progress", no_progress, "no progress output");

  hvs::app::SynthCommandArgs synth;
  auto* s = app.add_subcommand("synth", "render a BOP scene's ground truth as a Kinect-like RGB-D frame (rgb/, depth/)");
  s->add_option("--dataset", synth.dataset, "BOP dataset root (its scene_gt.json is rendered)")->required();
  s->add_option("--scene", synth.scene, "only this scene_id")->check(CLI::NonNegativeNumber);
  s->add_option("--im-id", synth.im_id, "only this im_id")->check(CLI::NonNegativeNumber);
  s->add_flag("--table", synth.table, "a wooden table top at world z = 0 (needs cam_R_w2c/cam_t_w2c)");
  s->add_flag("--clean", synth.clean, "no sensor noise and no holes");
  s->add_flag("--before", synth.before,
              "also the scene without its objects (same sensor, same seed) into rgb_before/ and depth_before/");
  s->add_option("--seed", synth.seed, "random seed");
  s->add_option("--light", synth.light, "point light position in the world frame [m]")->expected(3);

  auto* d = app.add_subcommand("devices", "list the Vulkan devices and the one hvs selects");

  hvs::app::ServeCommandArgs serve;
  auto* sv = app.add_subcommand("serve", "the verification service (gRPC): Verify, VerifyStream, ScorePose, "
                                          "ScanStream, UploadModel, ListModels; health, reflection, metrics");
  sv->add_option("--listen", serve.listen, "host:port to serve gRPC on (port 0: any free port)");
  sv->add_option("--models", serve.models, "folder of obj_XXXXXX.{ply,glb,gltf} models (uploads are stored here)")
      ->required();
  sv->add_option("--params", serve.params,
                 "settings file (JSON, `hvs params` prints the defaults): verdicts, scene terms and search defaults of "
                 "Verify, and everything of Recognize")
      ->check(CLI::ExistingFile);
  sv->add_option("--cascade", serve.cascade,
                 "coarse-to-fine verification, same verdicts: on (default) or off; a request's options.cascade "
                 "overrides it")
      ->check(CLI::IsMember({"on", "off"}));
  sv->add_option("--token-file", serve.token_file, "file whose first line is the bearer token every call needs");
  sv->add_option("--tls-cert", serve.tls_cert, "PEM certificate chain: serve TLS");
  sv->add_option("--tls-key", serve.tls_key, "PEM private key of --tls-cert");
  sv->add_option("--tls-client-ca", serve.tls_client_ca, "PEM CA: require client certificates it signed (mTLS)");
  sv->add_option("--metrics", serve.metrics, "host:port for Prometheus metrics at /metrics (off by default)");
  sv->add_option("--access-log", serve.access_log, "JSON-lines access log: - (stderr, default), a file, or ''");
  sv->add_option("--port-file", serve.port_file, "write the bound gRPC port to this file once serving");
  sv->add_option("--backend", serve.backend, "gpu (Vulkan) or cpu (reference)")->transform(kBackends);
  sv->add_option("--device", serve.device, "Vulkan device name (substring); default $HVS_VK_DEVICE or the best");
  sv->add_option("--queue", serve.queue, "requests that may wait for the device; beyond: RESOURCE_EXHAUSTED")
      ->check(CLI::Range(1, 100000));
  sv->add_option("--batch-wait-ms", serve.batch_wait_ms,
                 "how long a ScorePose/independent Verify waits for others on the same frame to share its batch")
      ->check(CLI::Range(0.0, 1000.0));
  sv->add_option("--max-hypotheses", serve.max_hypotheses, "hypotheses per request");
  sv->add_option("--max-pixels", serve.max_pixels, "pixels per frame");
  sv->add_option("--max-message-mb", serve.max_message_mb, "largest request message [MiB]")->check(CLI::Range(1, 2000));
  sv->add_option("--max-connection-age-s", serve.max_connection_age_s,
                 "close connections after this long so clients rebalance over servers (0 = never)");
  sv->add_option("--drain-timeout-s", serve.drain_timeout_s, "SIGTERM: how long in-flight calls may take to finish");
  sv->add_option("--web", serve.web,
                 "host:port of the operator's live 3D view (three.js page; off by default; use 127.0.0.1 unless "
                 "others must reach it; the token applies)");
  sv->add_option("--web-port-file", serve.web_port_file, "write the bound web port to this file once serving");
  sv->add_option("--web-dir", serve.web_dir, "the page's files (default: server/web of the source tree)");
  sv->add_option("--three-dir", serve.three_dir, "three.js from npm (default: the source tree's .cache/node)");

  auto* pa = app.add_subcommand("params", "print every setting with its default as JSON (the form of --params)");

  hvs::app::ClientCommandArgs client;
  auto* cl = app.add_subcommand("client", "call a running `hvs serve`: verify, stream, score, recognize, upload, models");
  cl->add_option("action", client.action, "verify | stream | score | recognize | upload | models")
      ->required()
      ->check(CLI::IsMember({"verify", "stream", "score", "recognize", "upload", "models"}));
  cl->add_option("--server", client.server,
                 "gRPC target: host:port, ipv4:h1:p1,h2:p2 (round_robin over them) or dns:///name:port")
      ->required();
  cl->add_option("--token-file", client.token_file, "file whose first line is the bearer token");
  cl->add_option("--tls-ca", client.tls_ca, "PEM CA: connect with TLS and trust certificates it signed");
  cl->add_option("--tls-server-name", client.tls_server_name, "name expected in the server certificate");
  cl->add_option("--dataset", client.dataset, "BOP dataset root (verify, stream, score, recognize)");
  cl->add_option("--hypotheses", client.hypotheses, "BOP results CSV (verify, stream, score)");
  cl->add_option("--out", client.out,
                 "verify / recognize: results CSV of the accepted hypotheses or recognised objects (as `hvs verify` / "
                 "`hvs recognize --out`)");
  cl->add_option("--report", client.report, "verify / recognize: the responses as JSON");
  cl->add_option("--scene", client.scene, "only this scene_id")->check(CLI::NonNegativeNumber);
  cl->add_option("--im-id", client.im_id, "only this im_id")->check(CLI::NonNegativeNumber);
  cl->add_option("--search", client.search, "scene search: exhaustive, greedy, ga or none")
      ->check(CLI::IsMember({"none", "exhaustive", "greedy", "ga"}));
  cl->add_option("--support", client.support, "support plane: none, estimate or nx,ny,nz,d");
  cl->add_option("--clutter-weight", client.clutter_weight, "SceneParams clutter weight");
  cl->add_option("--pixel-stride", client.pixel_stride, "score every n-th pixel")->check(CLI::Range(1, 8));
  cl->add_option("--cascade", client.cascade, "coarse-to-fine verification: on or off (default: the server's)")
      ->check(CLI::IsMember({"on", "off"}));
  cl->add_option("--deadline-s", client.deadline_s, "deadline of each call [s]");
  cl->add_option("--repeat", client.repeat, "stream: send the images this many times")->check(CLI::Range(1, 100000));
  cl->add_option("--fps", client.fps, "stream: frames per second (0 = as fast as possible)");
  cl->add_option("--model", client.model_file, "upload: the model file (.ply in mm as BOP, or .glb)");
  cl->add_option("--class-id", client.class_id, "upload: the model id (default: the file stem, obj_XXXXXX)");
  cl->add_option("--before", client.before,
                 "recognize: depth PNG of the scene before the objects came (one image); default the scene's "
                 "depth_before/ when present");
  cl->add_option("--world-class-id", client.world_class_id,
                 "recognize: the model (uploaded before) that is the fixed surroundings, drawn at scene_camera.json's "
                 "cam_R_w2c / cam_t_w2c");
  cl->add_option("--models", client.models, "recognize: only these class ids, comma-separated (default: every model)");
  cl->add_flag("--depth-png", client.depth_png, "send depth as 16-bit PNG (0.1 mm units) instead of raw float");

  auto queue_options = [](CLI::App* c, hvs::app::QueueCommandArgs& q) {
    c->add_option("--nats", q.nats, "NATS server URL (the hub, or the site's leaf node)")->required();
    c->add_option("--creds", q.creds, "NATS credentials file")->check(CLI::ExistingFile);
    c->add_option("--token-file", q.token_file, "file whose first line is the NATS token")->check(CLI::ExistingFile);
    c->add_option("--user", q.user, "NATS user (deploy/nats/hub.conf)");
    c->add_option("--password-file", q.password_file, "file whose first line is the user's password")
        ->check(CLI::ExistingFile);
    c->add_option("--tls-ca", q.tls_ca, "PEM CA: connect with TLS, trusting certificates it signed")
        ->check(CLI::ExistingFile);
  };
  hvs::app::WorkerCommandArgs worker;
  auto* wk = app.add_subcommand("worker", "pull capture-site jobs from NATS JetStream, verify or recognise each, "
                                          "publish the result, acknowledge; SIGTERM drains");
  queue_options(wk, worker.queue);
  wk->add_option("--models", worker.models, "folder of obj_XXXXXX.{ply,glb,gltf} models")->required();
  wk->add_option("--params", worker.params, "settings file (as `hvs serve --params`)")->check(CLI::ExistingFile);
  wk->add_option("--backend", worker.backend, "gpu (Vulkan) or cpu (reference)")->transform(kBackends);
  wk->add_option("--device", worker.device, "Vulkan device name (substring); default $HVS_VK_DEVICE or the best");
  wk->add_option("--concurrency", worker.concurrency, "jobs in flight at once")->check(CLI::Range(1, 64));
  wk->add_option("--metrics", worker.metrics, "host:port for Prometheus metrics at /metrics (off by default)");
  wk->add_option("--metrics-port-file", worker.metrics_port_file, "write the bound metrics port to this file");
  wk->add_option("--name", worker.name, "this worker's name in its results (default host:pid)");
  wk->add_option("--ack-wait-s", worker.ack_wait_s,
                 "a job not acknowledged within this goes to another worker (set when the consumer is made)")
      ->check(CLI::Range(0.1, 86400.0));
  wk->add_option("--max-deliver", worker.max_deliver,
                 "deliveries of a job at most; the last is answered ABORTED (set when the consumer is made)")
      ->check(CLI::Range(1, 1000));
  wk->add_option("--edge-site", worker.edge_sites,
                 "JetStream domain of a leaf-node site: its stream HVS_EDGE is sourced into the jobs stream "
                 "(repeat for more sites)");
  wk->add_option("--max-hypotheses", worker.max_hypotheses, "hypotheses per job");
  wk->add_option("--max-pixels", worker.max_pixels, "pixels per frame");

  hvs::app::SiteCommandArgs site;
  auto* st = app.add_subcommand("site", "a capture site: publish a dataset's images as queue jobs (verify with "
                                        "--hypotheses, else recognize), collect the results as `hvs verify` writes them");
  queue_options(st, site.queue);
  st->add_option("--site", site.site, "the site's name: jobs on hvs.jobs.<site>, results on hvs.results.<site>")
      ->required();
  st->add_option("--dataset", site.dataset, "BOP dataset root")->required();
  st->add_option("--hypotheses", site.hypotheses, "BOP results CSV: verify these (default: recognize)")
      ->check(CLI::ExistingFile);
  st->add_option("--out", site.out, "results CSV (BOP19 format, as `hvs verify` / `hvs recognize --out`)")->required();
  st->add_option("--report", site.report, "the results as JSON (hvs.v1.QueueResult each)");
  st->add_option("--journal", site.journal, "folder of the results collected so far (default <out>.journal)");
  st->add_option("--scene", site.scene, "only this scene_id")->check(CLI::NonNegativeNumber);
  st->add_option("--im-id", site.im_id, "only this im_id")->check(CLI::NonNegativeNumber);
  st->add_option("--search", site.search, "verify: scene search: exhaustive, greedy, ga or none")
      ->check(CLI::IsMember({"none", "exhaustive", "greedy", "ga"}));
  st->add_option("--models", site.models, "recognize: only these class ids, comma-separated");
  st->add_option("--hub-domain", site.hub_domain,
                 "on a leaf node: the hub's JetStream domain (jobs stored on the leaf's own stream HVS_EDGE, which "
                 "the hub sources, so frames published while the hub is away are verified when it returns)");
  st->add_option("--repeat", site.repeat, "send every image this many times, as separate jobs (load tests)")
      ->check(CLI::Range(1, 100000));
  st->add_flag("--depth-png", site.depth_png, "send depth as 16-bit PNG (0.1 mm) instead of raw float");
  st->add_option("--timeout-s", site.timeout_s,
                 "stop waiting after this long without a new result (exit 3; run again to collect the rest)")
      ->check(CLI::PositiveNumber);
  st->add_flag("--no-progress", no_progress, "no progress output");

  CLI11_PARSE(app, argc, argv);
  render.progress = verify.progress = recognize.progress = site.progress = !no_progress;
  if (r->parsed()) return hvs::app::run_render(render);
  if (v->parsed()) return hvs::app::run_verify(verify);
  if (g->parsed()) return hvs::app::run_recognize(recognize);
  if (s->parsed()) return hvs::app::run_synth(synth);
  if (d->parsed()) return hvs::app::run_devices();
  if (pa->parsed()) return hvs::app::run_params();
  if (sv->parsed()) return hvs::app::run_serve(serve);
  if (cl->parsed()) return hvs::app::run_client(client);
  if (wk->parsed()) return hvs::app::run_worker(worker);
  if (st->parsed()) return hvs::app::run_site(site);
  return 2;
}
