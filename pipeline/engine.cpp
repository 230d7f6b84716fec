#include "pipeline/engine.hpp"

#include <cstdio>

#include "render/cpu_renderer.hpp"
#include "render/gpu_renderer.hpp"
#include "verify/gpu_backend.hpp"

namespace hvs::pipeline {

std::string image_stem(int scene_id, int im_id) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06d_%06d", scene_id, im_id);
  return buf;
}

const char* backend_name(Backend b) { return b == Backend::Cpu ? "cpu" : "gpu"; }

Result<Backend> parse_backend(const std::string& name) {
  if (name == "cpu") return Backend::Cpu;
  if (name == "gpu") return Backend::Gpu;
  return Error{"unknown backend '" + name + "' (expected gpu or cpu)", ErrorCode::InvalidArgument};
}

Result<Engine> make_engine(Backend backend, const std::string& device, const RenderModelLibrary& library,
                           const VerifyParams& params) {
  Engine e;
  const RenderParams render;
  if (backend == Backend::Cpu) {
    e.backend = make_cpu_backend(library, render, params.evidence);
    e.renderer = std::make_unique<CpuRenderer>(library, render);
    return e;
  }
  vk::ContextOptions o;
  o.device_name = device;
  auto c = vk::Context::create(o);
  if (!c) return Error{c.message() + " (use --backend cpu to run without Vulkan)", c.error().code};
  e.context = std::move(c).value();
  e.device = e.context->info().name;
  auto b = make_gpu_backend(*e.context, library, render, params.evidence);
  if (!b) return b.error();
  e.backend = std::move(b).value();
  if (Status s = e.backend->warm_up(); !s) return Error{"warming up " + e.device + ": " + s.message(), s.error().code};
  auto g = GpuRenderer::create(*e.context, library, render);
  if (!g) return g.error();
  e.renderer = std::move(g).value();
  return e;
}

}  // namespace hvs::pipeline
