cmake_minimum_required(VERSION 3.22)
project(hvs VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(HVS_BUILD_TESTS "Build the GoogleTest suites" ON)
option(HVS_BUILD_BENCH "Build the benchmarks" ON)

# Shared warning flags, one INTERFACE target linked by every hvs target.
add_library(hvs_warnings INTERFACE)
target_compile_options(hvs_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wno-missing-field-initializers)
add_library(hvs::warnings ALIAS hvs_warnings)

# Where the third-party test data lives (../shared/data beside the checkout).
set(HVS_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Third-party test data")
get_filename_component(HVS_SHARED_DATA "${HVS_SHARED_DATA}" ABSOLUTE)

option(HVS_FUZZ "Build only core/ and the libFuzzer targets of fuzz/ (clang; scripts/fuzz.sh)" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Protobuf REQUIRED)  # CMake's FindProtobuf (Debian ships no protobuf-config.cmake)
if(HVS_FUZZ)
  # A separate build folder (build-fuzz) with nothing but core/ and the fuzz targets: no Vulkan.
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "HVS_FUZZ needs clang (CC=clang CXX=clang++): libFuzzer is part of clang")
  endif()
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
  find_package(nlohmann_json REQUIRED)
  # Coverage instrumentation and sanitizers for core/; the fuzz targets add the libFuzzer main.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
  add_subdirectory(core)
  add_subdirectory(proto)
  add_subdirectory(server)
  add_subdirectory(fuzz)
  return()
endif()
find_package(Vulkan REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(Threads REQUIRED)
find_package(gRPC CONFIG REQUIRED)  # libgrpc-dev: gRPC::grpc++, grpc++_reflection, grpc_cpp_plugin

add_subdirectory(shaders)
add_subdirectory(core)
add_subdirectory(render)
add_subdirectory(match)
add_subdirectory(verify)
add_subdirectory(pipeline)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(app)
add_subdirectory(tools)

if(HVS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(HVS_BUILD_BENCH)
  add_subdirectory(bench)
endif()
