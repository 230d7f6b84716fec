# verify/ tests: the evidence reference (score_tile) on hand-made tiles, verdicts on real LM-O and YCB-Video
# frames (HVS_SHARED_DATA, read only), correlation sites on the label box, automatic site selection.
set(HVS_VERIFY_TEST_LIBS hvs::verify GTest::gmock)
hvs_add_test(test_evidence SOURCES verify/test_evidence.cpp LIBS ${HVS_VERIFY_TEST_LIBS})
hvs_add_test(test_verdict SOURCES verify/test_verdict.cpp LIBS ${HVS_VERIFY_TEST_LIBS})
hvs_add_test(test_verify_real SOURCES verify/test_verify_real.cpp LIBS ${HVS_VERIFY_TEST_LIBS})
hvs_add_test(test_sites SOURCES verify/test_sites.cpp LIBS ${HVS_VERIFY_TEST_LIBS})
# GPU evidence (Vulkan compute) against the CPU reference.
hvs_add_test(test_gpu_scorer SOURCES verify/test_gpu_scorer.cpp LIBS hvs::verify GTest::gmock)
# Physical consistency: the OBB separating-axis test against brute force.
hvs_add_test(test_collision SOURCES verify/test_collision.cpp LIBS hvs::verify)
# Scene hypotheses: cells against the pixel reference, duplicates, collisions, pseudo-surfaces, search.
hvs_add_test(test_scene SOURCES verify/test_scene.cpp LIBS hvs::verify GTest::gmock)
# Scene composition on the GPU against the CPU reference cells.
hvs_add_test(test_gpu_scene SOURCES verify/test_gpu_scene.cpp LIBS hvs::verify GTest::gmock)
