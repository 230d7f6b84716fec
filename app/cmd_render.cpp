// `hvs render`: every image of a hypothesis file rendered with all of its hypotheses together.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "app/commands.hpp"
#include "pipeline/params_json.hpp"
#include "pipeline/dataset_models.hpp"
#include "app/progress.hpp"
#include "render/cpu_renderer.hpp"
#include "render/gpu_renderer.hpp"

namespace fs = std::filesystem;

namespace hvs::app {
using namespace hvs::pipeline;
namespace {

/// Depth as a colour picture: turbo colormap over the covered range, black where empty.
Status write_depth_vis(const std::string& path, const DepthImage& depth) {
  float lo = 1e30f, hi = 0;
  for (float d : depth.data)
    if (d > 0) lo = std::min(lo, d), hi = std::max(hi, d);
  cv::Mat gray(depth.height, depth.width, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < depth.height; ++v)
    for (int u = 0; u < depth.width; ++u) {
      const float d = depth.at(u, v);
      if (d > 0) gray.at<uint8_t>(v, u) = static_cast<uint8_t>(255 - 254 * (hi > lo ? (d - lo) / (hi - lo) : 0));
    }
  cv::Mat vis;
  cv::applyColorMap(gray, vis, cv::COLORMAP_TURBO);
  vis.setTo(cv::Scalar(0, 0, 0), gray == 0);
  try {
    if (!cv::imwrite(path, vis)) return Error{path + ": cannot be written"};
  } catch (const cv::Exception& e) {
    return Error{path + ": " + e.what()};
  }
  return {};
}

ColorImage to_rgb(const Image<Rgba8>& c) {
  ColorImage out(c.width, c.height);
  for (size_t i = 0; i < c.data.size(); ++i) out.data[i] = {c.data[i].r, c.data[i].g, c.data[i].b};
  return out;
}

}  // namespace

int run_render(const RenderCommandArgs& args) {
  auto dataset = open_bop_dataset(args.dataset);
  if (!dataset) return std::fprintf(stderr, "hvs render: %s\n", dataset.message().c_str()), 2;
  auto csv = read_bop_results(args.hypotheses);
  if (!csv) return std::fprintf(stderr, "hvs render: %s\n", csv.message().c_str()), 2;
  int failures = 0;
  for (const auto& e : csv->errors) {
    std::fprintf(stderr, "hvs render: skipped %s\n", e.message.c_str());
    ++failures;
  }
  std::error_code ec;
  fs::create_directories(args.out, ec);
  if (ec) return std::fprintf(stderr, "hvs render: cannot create %s: %s\n", args.out.c_str(), ec.message().c_str()), 2;

  // Models once, for every obj_id the file names.
  std::set<int> ids;
  for (const auto& r : csv->rows) ids.insert(r.hypothesis.model_id);
  LoadedModels loaded = load_dataset_models(*dataset, ids);
  RenderModelLibrary library;
  for (const auto& [id, m] : loaded.models)
    if (Status s = library.add(m); !s) loaded.failed.emplace(id, s.message());

  // Images in file order; rows of unknown models are reported with their line and left out.
  std::map<std::pair<int, int>, std::vector<Hypothesis>> images;
  for (const auto& r : csv->rows) {
    auto& hyps = images[{r.scene_id, r.im_id}];
    if (auto f = loaded.failed.find(r.hypothesis.model_id); f != loaded.failed.end()) {
      std::fprintf(stderr, "hvs render: %s line %d: unknown obj_id %d: %s\n", args.hypotheses.c_str(), r.line,
                   r.hypothesis.model_id, f->second.c_str());
      ++failures;
      continue;
    }
    hyps.push_back(r.hypothesis);
  }

  std::unique_ptr<vk::Context> ctx;
  std::unique_ptr<Renderer> renderer;
  if (args.renderer == "cpu") {
    renderer = std::make_unique<CpuRenderer>(library);
  } else {
    vk::ContextOptions o;
    o.device_name = args.device;
    auto c = vk::Context::create(o);
    if (!c) return std::fprintf(stderr, "hvs render: %s\n", c.message().c_str()), 2;
    ctx = std::move(c).value();
    auto g = GpuRenderer::create(*ctx, library);
    if (!g) return std::fprintf(stderr, "hvs render: %s\n", g.message().c_str()), 2;
    renderer = std::move(g).value();
    std::fprintf(stderr, "hvs render: Vulkan device %s\n", ctx->info().name.c_str());
  }

  std::map<int, std::map<int, BopCameraEntry>> cameras;  // per scene
  Progress progress("render", static_cast<long>(images.size()), args.progress);
  int written = 0;
  for (const auto& [key, hyps] : images) {
    const auto [scene, im] = key;
    progress.tick();
    char stem[64];
    std::snprintf(stem, sizeof stem, "%06d_%06d", scene, im);
    auto fail = [&](const std::string& why) {
      std::fprintf(stderr, "hvs render: scene %d image %d: %s\n", scene, im, why.c_str());
      ++failures;
    };
    if (!cameras.count(scene)) {
      auto cams = read_scene_camera(dataset->scene_dir(scene) + "/scene_camera.json");
      if (!cams) {
        fail(cams.message());
        cameras[scene] = {};
        continue;
      }
      cameras[scene] = std::move(cams).value();
    }
    auto cam_it = cameras[scene].find(im);
    if (cam_it == cameras[scene].end()) {
      fail("no entry in " + dataset->scene_dir(scene) + "/scene_camera.json");
      continue;
    }
    Camera cam = cam_it->second.camera;
    auto size = image_size(*dataset, scene, im);
    if (!size) {
      fail(size.message());
      continue;
    }
    cam.width = size->first;
    cam.height = size->second;
    auto out = renderer->render_full(cam, hyps);
    if (!out) {
      fail(out.message());
      continue;
    }
    const std::string base = (fs::path(args.out) / stem).string();
    for (Status s : {write_depth_png(base + "_depth.png", out->depth, 1.0),
                     write_color_png(base + "_color.png", to_rgb(out->color)),
                     write_depth_vis(base + "_depth_vis.png", out->depth)})
      if (!s) fail(s.message());
    ++written;
  }
  progress.finish();
  std::fprintf(stderr, "hvs render: %d image(s) written to %s, %d problem(s)\n", written, args.out.c_str(), failures);
  return failures == 0 ? 0 : (written > 0 ? 1 : 2);
}

int run_params() {
  std::printf("%s\n", pipeline::settings_json(pipeline::RecognizeSettings{}).dump(2).c_str());
  return 0;
}

int run_devices() {
  auto c = vk::Context::create();
  if (!c) return std::fprintf(stderr, "hvs devices: %s\n", c.message().c_str()), 2;
  for (const auto& d : (*c)->devices_found())
    std::printf("%s%s\n", d.name.c_str(), d.name == (*c)->info().name ? "  (selected)" : "");
  return 0;
}

}  // namespace hvs::app
