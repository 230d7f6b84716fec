# match/: segmentation (change detection, known world, support plane), Euclidean clustering, ICP and the
# candidate generators (multi-start ICP, point-pair features). PCL stays inside the .cpp files.
find_package(PCL 1.13 REQUIRED COMPONENTS common kdtree search features registration segmentation surface)
find_path(HVS_NANOFLANN_INCLUDE_DIR nanoflann.hpp REQUIRED)

add_library(hvs_match
  segment.cpp
  change_detection.cpp
  world_segmentation.cpp
  world_index.cpp
  cluster.cpp
  plane.cpp
  icp.cpp
  resting.cpp
  candidates.cpp
  ppf.cpp
  polish.cpp
)
add_library(hvs::match ALIAS hvs_match)
target_include_directories(hvs_match PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(hvs_match SYSTEM PRIVATE ${HVS_NANOFLANN_INCLUDE_DIR} ${PCL_INCLUDE_DIRS})
target_compile_definitions(hvs_match PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(hvs_match
  PUBLIC hvs::core
  PRIVATE hvs::warnings pcl_common pcl_surface)  # only ConvexHull (qhull) is used; the tests use the rest
set_source_files_properties(icp.cpp polish.cpp candidates.cpp PROPERTIES COMPILE_OPTIONS "-O3")
