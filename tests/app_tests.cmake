# The `hvs` command line, run as a user would.
hvs_add_test(test_cli_render SOURCES app/test_cli_render.cpp LIBS GTest::gmock opencv_core opencv_imgcodecs)
add_dependencies(test_cli_render hvs)
target_compile_definitions(test_cli_render PRIVATE HVS_CLI="$<TARGET_FILE:hvs>")
hvs_add_test(test_cli_verify SOURCES app/test_cli_verify.cpp
  LIBS GTest::gmock hvs::core nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs)
add_dependencies(test_cli_verify hvs)
target_compile_definitions(test_cli_verify PRIVATE HVS_CLI="$<TARGET_FILE:hvs>")
# The verified scene as .glb: Khronos validator (node, scripts/setup.sh installs it) and read-back poses.
hvs_add_test(test_scene_export SOURCES app/test_scene_export.cpp
  LIBS GTest::gmock hvs::pipeline nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs)
add_dependencies(test_scene_export hvs)
target_compile_definitions(test_scene_export PRIVATE HVS_CLI="$<TARGET_FILE:hvs>")
hvs_add_test(test_cli_recognize SOURCES app/test_cli_recognize.cpp
  LIBS GTest::gmock hvs::core nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs)
add_dependencies(test_cli_recognize hvs)
target_compile_definitions(test_cli_recognize PRIVATE HVS_CLI="$<TARGET_FILE:hvs>")
hvs_add_test(test_cli_recognize_real SOURCES app/test_cli_recognize_real.cpp LIBS hvs::core)
add_dependencies(test_cli_recognize_real hvs)
target_compile_definitions(test_cli_recognize_real PRIVATE HVS_CLI="$<TARGET_FILE:hvs>")
hvs_add_test(test_cli_params SOURCES app/test_cli_params.cpp LIBS GTest::gmock nlohmann_json::nlohmann_json)
add_dependencies(test_cli_params hvs)
target_compile_definitions(test_cli_params PRIVATE HVS_CLI="$<TARGET_FILE:hvs>")
# The labelled benchmark's targets (issue 18), scored by the bench's evaluator.
if(HVS_BUILD_BENCH)
  hvs_add_test(test_hv_synthetic SOURCES app/test_hv_synthetic.cpp LIBS hvs::core)
  add_dependencies(test_hv_synthetic hvs eval_hv_synthetic)
  target_compile_definitions(test_hv_synthetic PRIVATE HVS_CLI="$<TARGET_FILE:hvs>"
    HVS_EVAL="$<TARGET_FILE:eval_hv_synthetic>")
endif()
# The cascade gives the rows of --cascade off on every dataset with hypotheses (issue 19).
hvs_add_test(test_cli_cascade SOURCES app/test_cli_cascade.cpp
  LIBS GTest::gmock hvs::core nlohmann_json::nlohmann_json)
add_dependencies(test_cli_cascade hvs)
target_compile_definitions(test_cli_cascade PRIVATE HVS_CLI="$<TARGET_FILE:hvs>")
