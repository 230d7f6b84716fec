# render/ tests: the CPU reference renderer (analytic checks) and the Vulkan renderer against it.
hvs_add_test(test_cpu_renderer SOURCES render/test_cpu_renderer.cpp render/test_cpu_renderer_scenes.cpp LIBS hvs::render)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/render/test_gpu_renderer.cpp)
  hvs_add_test(test_gpu_renderer SOURCES render/test_gpu_renderer.cpp LIBS hvs::render)
endif()
# The demo assets of assets/ (tools/make_assets.cpp) through the glTF loader and the CPU renderer.
hvs_add_test(test_assets SOURCES render/test_assets.cpp LIBS hvs::render)
