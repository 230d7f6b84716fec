# server/: the network service (`hvs serve`), its clients (`hvs client`) and what they share.
# hvs_convert: the only code between protobuf and core types, one file each way (also fuzzed: fuzz/fuzz_convert.cpp).
add_library(hvs_convert STATIC convert.cpp convert_out.cpp)
target_include_directories(hvs_convert PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs_convert PUBLIC hvs::core hvs::proto_messages PRIVATE hvs::warnings opencv_core opencv_imgcodecs)
add_library(hvs::convert ALIAS hvs_convert)
if(HVS_FUZZ)
  # Without Vulkan: verdicts and evidence parameters (plain C++) are all of verify/ and render/ it needs.
  target_sources(hvs_convert PRIVATE ${PROJECT_SOURCE_DIR}/verify/verdict.cpp ${PROJECT_SOURCE_DIR}/render/evidence.cpp)
  return()
endif()
target_link_libraries(hvs_convert PUBLIC hvs::verify)

# hvs_http: a small HTTP/1.1 server and Prometheus metrics (no gRPC): the metrics port and the web view.
add_library(hvs_http STATIC http_server.cpp metrics.cpp)
target_include_directories(hvs_http PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs_http PUBLIC hvs::core Threads::Threads PRIVATE hvs::warnings)
add_library(hvs::http ALIAS hvs_http)


# hvs_queue: the durable work queue of capture sites and workers, NATS JetStream through Debian's libnats-dev.
# Through pkg-config: Debian 12's cnats-config.cmake names a libnats_static.a that the package does not ship, so
# find_package(cnats) fails.
find_package(PkgConfig REQUIRED)
pkg_check_modules(NATS REQUIRED IMPORTED_TARGET libnats)
add_library(hvs_queue STATIC job_queue.cpp)
target_include_directories(hvs_queue PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs_queue PUBLIC hvs::core PRIVATE PkgConfig::NATS hvs::warnings)
add_library(hvs::queue ALIAS hvs_queue)

find_package(OpenSSL REQUIRED)
# hvs_server: the transport -- service, scheduler, model store, web view, client helpers. The commands that run
# them (`hvs serve`, `hvs client`) are app/'s.
add_library(hvs_server STATIC model_store.cpp scheduler.cpp service.cpp service_recognize.cpp responses.cpp client.cpp
  web_view.cpp queue_worker.cpp)
target_include_directories(hvs_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs_server
  PUBLIC hvs_convert hvs::proto hvs::http hvs::queue hvs::pipeline gRPC::grpc++
  PRIVATE hvs::warnings hvs::match OpenSSL::Crypto nlohmann_json::nlohmann_json)
add_library(hvs::server ALIAS hvs_server)
