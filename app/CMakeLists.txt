# app/: the `hvs` command line only -- main, one file per command, the progress bar. The work is pipeline/'s
# (and server/'s for `hvs serve` / `hvs client`).
add_executable(hvs main.cpp cmd_render.cpp cmd_verify.cpp cmd_recognize.cpp cmd_synth.cpp cmd_serve.cpp cmd_client.cpp
  cmd_worker.cpp cmd_site.cpp command_util.cpp dataset_requests.cpp progress.cpp synth.cpp)
target_include_directories(hvs PRIVATE ${PROJECT_SOURCE_DIR})
# `hvs --version`: the project's version and the commit the build was configured at.
execute_process(COMMAND git rev-parse --short HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
  OUTPUT_VARIABLE HVS_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT HVS_COMMIT)
  set(HVS_COMMIT "unknown")
endif()
target_compile_definitions(hvs PRIVATE HVS_VERSION="${PROJECT_VERSION}" HVS_COMMIT="${HVS_COMMIT}")
# Where `hvs serve --web` finds its page and three.js by default (--web-dir / --three-dir override them).
target_compile_definitions(hvs PRIVATE HVS_WEB_DIR="${PROJECT_SOURCE_DIR}/server/web"
  HVS_THREE_DIR="${PROJECT_SOURCE_DIR}/.cache/node/node_modules/three")
target_link_libraries(hvs PRIVATE hvs::pipeline hvs::server hvs::queue hvs::core hvs::render hvs::verify hvs::match
  hvs::warnings CLI11::CLI11 nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs
  Threads::Threads gRPC::grpc++ gRPC::grpc++_reflection)
