# verify/ tests: the evidence reference (score_tile) on hand-made tiles, verdicts on real LM-O and YCB-Video
# frames (HVS_SHARED_DATA, read only), correlation sites on the label box, automatic site selection.
set(HVS_VERIFY_TEST_LIBS hvs::verify GTest::gmock)
hvs_add_test(test_evidence SOURCES verify/test_evidence.cpp LIBS ${HVS_VERIFY_TEST_LIBS})
hvs_add_test(test_verdict SOURCES verify/test_verdict.cpp LIBS ${HVS_VERIFY_TEST_LIBS})
hvs_add_test(test_verify_real SOURCES verify/test_verify_real.cpp LIBS ${HVS_VERIFY_TEST_LIBS})
# The cascade (verify/cascade.hpp): levels, margin, and its bound on the real frames.
hvs_add_test(test_cascade SOURCES verify/test_cascade.cpp LIBS ${HVS_VERIFY_TEST_LIBS})
hvs_add_test(test_sites SOURCES verify/test_sites.cpp LIBS ${HVS_VERIFY_TEST_LIBS})
# GPU evidence (Vulkan compute) against the CPU reference.
hvs_add_test(test_gpu_scorer SOURCES verify/test_gpu_scorer.cpp LIBS hvs::verify GTest::gmock)
# Physical consistency: the OBB separating-axis test against brute force.
hvs_add_test(test_collision SOURCES verify/test_collision.cpp LIBS hvs::verify)
# Scene hypotheses: cells against the pixel reference, duplicates, collisions, pseudo-surfaces, search.
hvs_add_test(test_scene SOURCES verify/test_scene.cpp LIBS hvs::verify GTest::gmock)
# Scene composition on the GPU against the CPU reference cells.
hvs_add_test(test_gpu_scene SOURCES verify/test_gpu_scene.cpp LIBS hvs::verify GTest::gmock)
# Physical consistency from the models: touching at 1 mm never collides, 10 mm in always (core/solid.hpp).
hvs_add_test(test_collision_solid SOURCES verify/test_collision_solid.cpp LIBS hvs::verify GTest::gmock)
# Depth holes the sensor could not have measured (core/depth_holes.hpp), and what the evidence makes of them.
hvs_add_test(test_depth_holes SOURCES core/test_depth_holes.cpp LIBS hvs::verify GTest::gmock)
