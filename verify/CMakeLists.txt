# verify/: verdicts on object hypotheses, correlation-site selection, the CPU evidence backend.
add_library(hvs_verify
  verdict.cpp
  cascade.cpp
  sites.cpp
  verifier.cpp
  gpu_backend.cpp
  collision.cpp
  scene.cpp
  search.cpp
  scene_verifier.cpp
)
add_library(hvs::verify ALIAS hvs_verify)
target_include_directories(hvs_verify PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs_verify
  PUBLIC hvs::render
  PRIVATE hvs::warnings opencv_core opencv_imgproc Threads::Threads)
