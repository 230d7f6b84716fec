// libFuzzer target: the BOP19 results CSV (scene_id,im_id,obj_id,score,R,t,time).
#include "core/bop.hpp"
#include "fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static hvs::fuzz::InputFile file("input.csv");
  const hvs::Result<hvs::BopResults> r = hvs::read_bop_results(file.write(data, size), 100'000);
  if (r) {
    if (r->rows.size() > 100'000) std::abort();
    for (const hvs::BopResultRow& row : r->rows)
      if (row.scene_id < 0 || row.im_id < 0 || row.hypothesis.model_id < 0 || !row.hypothesis.T_cam_model.R.allFinite())
        std::abort();
  }
  return 0;
}
