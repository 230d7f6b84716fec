#pragma once
// The real LM-O sample of ../shared/data (scene 2, image 3): the frame, the can model (obj 5) and its
// ground-truth pose, loaded through hvs's own readers.
#include <string>

#include "core/bop.hpp"

namespace hvs::test {

struct LmoCan {
  Frame frame;
  Model can;
  Pose gt;  ///< T_cam_model of the can
};

inline Result<LmoCan> load_lmo_can() {
  auto ds = open_bop_dataset(std::string(HVS_SHARED_DATA) + "/bop_lmo_sample");
  if (!ds) return ds.error();
  auto frame = load_bop_frame(*ds, 2, 3);
  if (!frame) return frame.error();
  auto gt = read_scene_gt(ds->scene_dir(2) + "/scene_gt.json");
  if (!gt) return gt.error();
  auto can = load_bop_model(*ds, 5);
  if (!can) return can.error();
  for (const auto& e : gt->at(3))
    if (e.obj_id == 5) return LmoCan{std::move(frame).value(), std::move(can).value(), e.T_cam_model};
  return Error{"bop_lmo_sample: no ground truth for obj 5 in image 3"};
}

}  // namespace hvs::test
