#pragma once
// An object hypothesis: which known model, at which pose in the camera frame.
#include <string>

#include "core/pose.hpp"

namespace hvs {

struct Hypothesis {
  int model_id = 0;        ///< Model::id (BOP obj_id)
  Pose T_cam_model;        ///< model -> camera [m]
  double prior_score = 0;  ///< score given by whoever proposed it (BOP CSV `score`)
};

/// A key naming what a hypothesis shows: its model and the bits of its pose (not its prior score). Equal keys,
/// equal renders and evidence on one frame; for caches of those.
inline std::string pose_key(const Hypothesis& h) {
  std::string k(reinterpret_cast<const char*>(&h.model_id), sizeof h.model_id);
  k.append(reinterpret_cast<const char*>(h.T_cam_model.R.data()), 9 * sizeof(double));
  k.append(reinterpret_cast<const char*>(h.T_cam_model.t.data()), 3 * sizeof(double));
  return k;
}

}  // namespace hvs
