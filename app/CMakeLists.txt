# app/: the `hvs` command-line entry point (subcommands over the modules).
add_executable(hvs main.cpp cmd_render.cpp cmd_verify.cpp cmd_recognize.cpp cmd_synth.cpp dataset_models.cpp
  engine.cpp recognize_polish.cpp progress.cpp overlays.cpp verify_report.cpp synth.cpp scene_export.cpp)
target_include_directories(hvs PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs PRIVATE hvs::core hvs::render hvs::verify hvs::match hvs::warnings CLI11::CLI11
  nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs)
