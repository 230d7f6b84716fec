# bench/: benchmarks with recorded results (see bench/README.md).
add_executable(bench_render bench_render.cpp)
target_include_directories(bench_render PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_render PRIVATE hvs::core hvs::render hvs::warnings)
target_compile_definitions(bench_render PRIVATE HVS_SHARED_DATA="${HVS_SHARED_DATA}")

add_executable(bench_verify bench_verify.cpp)
target_include_directories(bench_verify PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_verify PRIVATE hvs::core hvs::render hvs::verify hvs::pipeline hvs::warnings)
target_compile_definitions(bench_verify PRIVATE HVS_SHARED_DATA="${HVS_SHARED_DATA}" HVS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(bench_scene bench_scene.cpp)
target_include_directories(bench_scene PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_scene PRIVATE hvs::core hvs::render hvs::verify hvs::warnings)
target_compile_definitions(bench_scene PRIVATE HVS_SHARED_DATA="${HVS_SHARED_DATA}")

# match/: scan against a known building (Google Benchmark).
find_package(benchmark REQUIRED)
add_executable(bench_match bench_match.cpp)
target_include_directories(bench_match PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_match PRIVATE hvs::match hvs::warnings benchmark::benchmark)

# match/ ICP per start and per pair against PCL's ICP on the same clouds (PCL only in this file, as in the tests).
find_package(PCL 1.13 REQUIRED COMPONENTS common kdtree search registration)
add_executable(bench_icp bench_icp.cpp)
target_include_directories(bench_icp PRIVATE ${PROJECT_SOURCE_DIR})
target_include_directories(bench_icp SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(bench_icp PRIVATE ${PCL_DEFINITIONS} HVS_SHARED_DATA="${HVS_SHARED_DATA}")
target_compile_options(bench_icp PRIVATE -Wno-array-bounds)  # GCC 12 false positive in Eigen::umeyama via PCL
target_link_libraries(bench_icp PRIVATE hvs::match hvs::core hvs::warnings benchmark::benchmark pcl_common pcl_kdtree
  pcl_search pcl_registration)

# server/: load generator for `hvs serve` (gRPC), with the batch CLI timed on the same work.
add_executable(bench_serve bench_serve.cpp serve_process.cpp)
target_include_directories(bench_serve PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_serve PRIVATE hvs::server hvs::warnings)

# server/: the HTTP side under a flood of idle connections, hvs's server against Debian's cpp-httplib.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HVS_HTTPLIB IMPORTED_TARGET cpp-httplib)
if(HVS_HTTPLIB_FOUND)
  add_executable(bench_http_flood bench_http_flood.cpp)
  target_include_directories(bench_http_flood PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(bench_http_flood PRIVATE hvs::http hvs::warnings PkgConfig::HVS_HTTPLIB Threads::Threads)
endif()

# The labelled development benchmark (../shared/data/hv_synthetic_dev): bench/hv_synthetic.sh runs verify and
# recognize on it and this scores them.
add_executable(eval_hv_synthetic eval_hv_synthetic.cpp)
target_include_directories(eval_hv_synthetic PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(eval_hv_synthetic PRIVATE hvs::core hvs::warnings nlohmann_json::nlohmann_json)
