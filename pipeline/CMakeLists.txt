# pipeline/: what every front door shares (the command line, the gRPC service, queue workers): the engine on a
# device, recognize_image, the verified-scene export, the pictures and report.json. No protobuf, no sockets,
# no command-line flags: those are server/'s and app/'s.
add_library(hvs_pipeline STATIC
  engine.cpp
  dataset_models.cpp
  scene_export.cpp
  pictures.cpp
  report.cpp
  recognize.cpp
  recognize_candidates.cpp
  recognize_report.cpp
  params_json.cpp
)
add_library(hvs::pipeline ALIAS hvs_pipeline)
target_include_directories(hvs_pipeline PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs_pipeline
  PUBLIC hvs::core hvs::render hvs::verify hvs::match nlohmann_json::nlohmann_json
  PRIVATE hvs::warnings opencv_core opencv_imgproc opencv_imgcodecs Threads::Threads)
