# core/: value types and file formats. No Vulkan, no PCL.
add_library(hvs_core
  camera.cpp
  pose.cpp
  frame.cpp
  model.cpp
  point_ops.cpp
  plane.cpp
  normals.cpp
  solid.cpp
  depth_holes.cpp
  gltf_loader.cpp
  gltf_parse.cpp
  gltf_accessor.cpp
  ply_loader.cpp
  pcd_loader.cpp
  model_io.cpp
  model_files.cpp
  file_access.cpp
  bop_dataset.cpp
  bop_csv.cpp
  image_io.cpp
  glb_writer.cpp
)
add_library(hvs::core ALIAS hvs_core)
target_include_directories(hvs_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hvs_core
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE hvs::warnings opencv_core opencv_imgcodecs opencv_imgproc)

# tinygltf (Debian libtinygltf-dev) is compiled into gltf_parse.cpp together with stb_image / stb_image_write
# (libstb-dev, headers in /usr/include/stb). Other targets may include <tiny_gltf.h> (without defining
# TINYGLTF_IMPLEMENTATION) and link hvs::core to use tinygltf's reader and writer.
find_path(HVS_STB_INCLUDE_DIR stb_image.h PATH_SUFFIXES stb REQUIRED)
find_path(HVS_TINYGLTF_INCLUDE_DIR tiny_gltf.h REQUIRED)
find_path(HVS_NANOFLANN_INCLUDE_DIR nanoflann.hpp REQUIRED)  # core/kdtree.hpp (Debian libnanoflann-dev)
target_include_directories(hvs_core SYSTEM PRIVATE ${HVS_TINYGLTF_INCLUDE_DIR} ${HVS_STB_INCLUDE_DIR})
target_include_directories(hvs_core SYSTEM PUBLIC ${HVS_NANOFLANN_INCLUDE_DIR})
