# app/: the `hvs` command-line entry point (subcommands over the modules).
# hvs_app_common: what the batch commands and the service share (engine, dataset models, scene export).
add_library(hvs_app_common STATIC engine.cpp dataset_models.cpp scene_export.cpp overlays.cpp)
target_include_directories(hvs_app_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs_app_common PUBLIC hvs::core hvs::render hvs::verify nlohmann_json::nlohmann_json
  PRIVATE hvs::warnings opencv_core opencv_imgproc opencv_imgcodecs)

add_executable(hvs main.cpp cmd_render.cpp cmd_verify.cpp cmd_recognize.cpp recognizer.cpp cmd_synth.cpp
  progress.cpp verify_report.cpp synth.cpp)
target_include_directories(hvs PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs PRIVATE hvs_app_common hvs::server hvs::core hvs::render hvs::verify hvs::match hvs::warnings
  CLI11::CLI11 nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs Threads::Threads)
