#pragma once
// The GPU evidence backend: GpuScorer (Vulkan raster + compute) behind the EvidenceBackend interface.
#include <memory>

#include "render/gpu_scorer.hpp"
#include "verify/verifier.hpp"

namespace hvs {

/// The context and the library must outlive the backend.
Result<std::unique_ptr<EvidenceBackend>> make_gpu_backend(const vk::Context& context, const RenderModelLibrary& models,
                                                          const RenderParams& render, const EvidenceParams& evidence,
                                                          const GpuRendererOptions& options = {});

}  // namespace hvs
