# tools/: generators run by hand. hvs_make_assets writes the demo models of assets/ (assets/README.md).
add_library(hvs_glb_writer STATIC mesh_shapes.cpp)
target_include_directories(hvs_glb_writer PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs_glb_writer
  PUBLIC hvs::core Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE hvs::warnings)

add_executable(hvs_make_assets make_assets.cpp)
target_link_libraries(hvs_make_assets PRIVATE hvs_glb_writer hvs::warnings opencv_core opencv_imgproc opencv_imgcodecs)

add_executable(hvs_make_demo_scene make_demo_scene.cpp)
target_link_libraries(hvs_make_demo_scene PRIVATE hvs::warnings Eigen3::Eigen)
