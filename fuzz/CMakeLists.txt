# libFuzzer targets, one per parser (configure with -DHVS_FUZZ=ON and clang; scripts/fuzz.sh does it all).
# They link hvs::core only: no Vulkan. Seeds, dictionaries and regression inputs: fuzz/README.md.
foreach(target fuzz_gltf fuzz_ply fuzz_pcd fuzz_bop_json fuzz_bop_csv fuzz_png)
  add_executable(${target} ${target}.cpp)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${target} PRIVATE hvs::core hvs::warnings)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()

# The service's request conversion (server/convert.cpp): protobuf messages, no gRPC, no Vulkan.
add_executable(fuzz_convert fuzz_convert.cpp)
target_include_directories(fuzz_convert PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(fuzz_convert PRIVATE hvs_convert hvs::warnings)
target_link_options(fuzz_convert PRIVATE -fsanitize=fuzzer)
