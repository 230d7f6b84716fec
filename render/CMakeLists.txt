# render/: renderable models (LOD), the CPU reference renderer and the Vulkan batch renderer.
find_package(meshoptimizer CONFIG REQUIRED)
add_library(hvs_render
  render_model.cpp
  renderer.cpp
  cpu_renderer.cpp
  cpu_raster.cpp
  observed.cpp
  evidence.cpp
  vk_context.cpp
  gpu_raster_pipeline.cpp
  gpu_renderer.cpp
  gpu_renderer_state.cpp
  gpu_scorer.cpp
  gpu_compose.cpp
  gpu_compute.cpp
  scene_cells.cpp
)
add_library(hvs::render ALIAS hvs_render)
target_include_directories(hvs_render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs_render
  PUBLIC hvs::core Vulkan::Vulkan
  PRIVATE hvs::warnings hvs::shaders meshoptimizer::meshoptimizer Threads::Threads)
