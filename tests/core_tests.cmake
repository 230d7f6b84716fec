# core/ tests: value types, model loaders (glTF, PLY, PCD), BOP dataset and results CSV, against the real
# third-party files in HVS_SHARED_DATA (read only; damaged copies are written to temp folders at run time).
set(HVS_CORE_TEST_LIBS hvs::core GTest::gmock)
hvs_add_test(test_core_types SOURCES core/test_types.cpp LIBS ${HVS_CORE_TEST_LIBS})
hvs_add_test(test_core_parallel SOURCES core/test_parallel.cpp LIBS ${HVS_CORE_TEST_LIBS})
hvs_add_test(test_core_model SOURCES core/test_model.cpp LIBS ${HVS_CORE_TEST_LIBS})
# test_gltf writes files with tinygltf's writer, compiled into hvs::core (gltf_parse.cpp).
hvs_add_test(test_core_gltf SOURCES core/test_gltf.cpp core/test_util.cpp LIBS ${HVS_CORE_TEST_LIBS})
hvs_add_test(test_core_ply SOURCES core/test_ply.cpp core/test_util.cpp LIBS ${HVS_CORE_TEST_LIBS})
hvs_add_test(test_core_pcd SOURCES core/test_pcd.cpp core/test_util.cpp LIBS ${HVS_CORE_TEST_LIBS})
hvs_add_test(test_core_bop SOURCES core/test_bop.cpp core/test_util.cpp
             LIBS ${HVS_CORE_TEST_LIBS} opencv_core opencv_imgcodecs)
hvs_add_test(test_core_csv SOURCES core/test_csv.cpp core/test_util.cpp LIBS ${HVS_CORE_TEST_LIBS})
# Limits by construction and the regression inputs of the fuzzers (fuzz/regressions/, HARDENING.md).
hvs_add_test(test_core_hardening SOURCES core/test_hardening.cpp core/test_util.cpp LIBS ${HVS_CORE_TEST_LIBS})
# Files that model files name: confined to the model's folder, refused for bytes from the network.
hvs_add_test(test_core_file_access SOURCES core/test_file_access.cpp core/test_util.cpp LIBS ${HVS_CORE_TEST_LIBS})
