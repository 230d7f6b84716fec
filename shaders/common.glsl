// Shared by the raster shaders: per-hypothesis instance data of a batch (std430).
struct Instance {
  mat4 model_view;  // T_cam_model, column-major: model [m] -> OpenCV camera [m]
  vec4 intrinsics;  // fx, fy, cx, cy of the frame [px]
  vec4 roi;         // u0, v0, width, height of the tile in the frame [px]
  vec4 atlas;       // x, y of the tile in the atlas [px]; near, far [m]
  ivec4 misc;       // x: id written to the instance image, y: flags (1 = textured)
};
