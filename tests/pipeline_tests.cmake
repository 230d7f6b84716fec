# pipeline/: recognize_image, the pictures (golden images) and the scene export, in-process.
hvs_add_test(test_pipeline_recognize SOURCES pipeline/test_recognize.cpp LIBS GTest::gmock hvs::pipeline)
hvs_add_test(test_pipeline_params SOURCES pipeline/test_params.cpp LIBS GTest::gmock hvs::pipeline)
# Golden images (tests/golden/, tests/support/golden.hpp); scripts/approve_goldens.sh rewrites them.
hvs_add_test(test_pipeline_pictures SOURCES pipeline/test_pictures.cpp LIBS GTest::gmock hvs::pipeline)
