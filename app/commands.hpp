#pragma once
// The `hvs` subcommands. Each returns the process exit code: 0 all good, 1 some inputs failed
// (reported on stderr, the rest processed), 2 nothing could be done.
#include <string>

namespace hvs::app {

struct RenderCommandArgs {
  std::string dataset;     ///< BOP dataset root
  std::string hypotheses;  ///< BOP results CSV
  std::string out;         ///< output folder
  std::string renderer = "gpu";  ///< gpu | cpu
  std::string device;      ///< Vulkan device name substring
  bool progress = true;
};

int run_render(const RenderCommandArgs& args);
int run_devices();

}  // namespace hvs::app
