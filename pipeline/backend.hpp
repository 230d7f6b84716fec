#pragma once
// Where evidence is computed and pictures are rendered: the choice every front door offers (--backend, the
// service's and the worker's settings). Kept apart from engine.hpp so that argument structs need no Vulkan headers.
#include <string>

#include "core/result.hpp"

namespace hvs::pipeline {

enum class Backend {
  Cpu,  ///< the plain C++ reference (render/cpu_renderer.hpp, score_tile)
  Gpu,  ///< Vulkan on one device: a discrete GPU, else an integrated one, else lavapipe
};

const char* backend_name(Backend b);  ///< "cpu", "gpu"
/// "cpu" / "gpu" (as the command line spells it); the error names the choices.
Result<Backend> parse_backend(const std::string& name);

}  // namespace hvs::pipeline
