#pragma once
// An object hypothesis: which known model, at which pose in the camera frame.
#include "core/pose.hpp"

namespace hvs {

struct Hypothesis {
  int model_id = 0;        ///< Model::id (BOP obj_id)
  Pose T_cam_model;        ///< model -> camera [m]
  double prior_score = 0;  ///< score given by whoever proposed it (BOP CSV `score`)
};

}  // namespace hvs
