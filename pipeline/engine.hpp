#pragma once
// What the commands that verify share: the evidence backend and a renderer on the device the user asked for,
// file stems, and wall-clock helpers.
#include <chrono>
#include <memory>
#include <string>

#include "pipeline/backend.hpp"
#include "render/renderer.hpp"
#include "render/vk_context.hpp"
#include "verify/verifier.hpp"

namespace hvs::pipeline {

using Clock = std::chrono::steady_clock;
inline double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// "{scene:06d}_{im:06d}": the stem of an image's output files.
std::string image_stem(int scene_id, int im_id);

/// The evidence backend and a renderer (for pictures, and for rendering a known world), both on the CPU
/// reference or on one Vulkan device (`device` picks it by name).
struct Engine {
  std::unique_ptr<vk::Context> context;
  std::unique_ptr<EvidenceBackend> backend;
  std::unique_ptr<Renderer> renderer;
  std::string device = "cpu";
};

/// The GPU backend is warmed up (EvidenceBackend::warm_up), so that its first-use costs fall here, at start-up.
/// Errors: no Vulkan device (NotFound; the message suggests --backend cpu), pipeline creation failures.
Result<Engine> make_engine(Backend backend, const std::string& device, const RenderModelLibrary& library,
                           const VerifyParams& params);

}  // namespace hvs::pipeline
