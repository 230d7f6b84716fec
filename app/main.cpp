// hvs: rendering-centric hypothesis verification. The command line is a thin layer over the modules.
#include <CLI/CLI.hpp>

#include "app/commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"hvs - rendering-centric hypothesis verification for 3D object recognition"};
  app.require_subcommand(1);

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

  auto* d = app.add_subcommand("devices", "list the Vulkan devices and the one hvs selects");

  CLI11_PARSE(app, argc, argv);
  render.progress = !no_progress;
  if (r->parsed()) return hvs::app::run_render(render);
  if (d->parsed()) return hvs::app::run_devices();
  return 2;
}
