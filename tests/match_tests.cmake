# match/ tests: change detection and known-world segmentation on synthetic images and meshes against brute
# force, clustering and the support plane (cross-checked with PCL on a real cloud), ICP on the real bunny scans
# (cross-checked with PCL's ICP), candidates and PPF on the real LM-O frame (HVS_SHARED_DATA, read only).
find_package(PCL 1.13 REQUIRED COMPONENTS common kdtree search features registration segmentation)
set(HVS_MATCH_PCL_TEST_LIBS hvs::match pcl_common pcl_kdtree pcl_search pcl_registration pcl_segmentation)
hvs_add_test(test_change_detection SOURCES match/test_change_detection.cpp LIBS hvs::match)
hvs_add_test(test_world_segmentation SOURCES match/test_world_segmentation.cpp LIBS hvs::match)
hvs_add_test(test_cluster_plane SOURCES match/test_cluster_plane.cpp LIBS ${HVS_MATCH_PCL_TEST_LIBS})
hvs_add_test(test_icp SOURCES match/test_icp.cpp LIBS ${HVS_MATCH_PCL_TEST_LIBS})
foreach(t test_cluster_plane test_icp)
  target_include_directories(${t} SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(${t} PRIVATE ${PCL_DEFINITIONS})
endforeach()
# GCC 12 false positive inside Eigen::umeyama as instantiated by PCL's ICP (Umeyama.h:151).
target_compile_options(test_icp PRIVATE -Wno-array-bounds)
hvs_add_test(test_candidates_lmo SOURCES match/test_candidates_lmo.cpp LIBS hvs::match)
hvs_add_test(test_candidates SOURCES match/test_candidates.cpp LIBS hvs::match)
hvs_add_test(test_ppf SOURCES match/test_ppf.cpp LIBS hvs::match)
hvs_add_test(test_polish SOURCES match/test_polish.cpp LIBS hvs::match)
