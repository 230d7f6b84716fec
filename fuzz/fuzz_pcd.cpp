// libFuzzer target: PCD, ascii, binary and binary_compressed (LZF).
#include "core/model_io.hpp"
#include "fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static hvs::fuzz::InputFile file("input.pcd");
  // Small clouds only: a loaded cloud gets PCA normals and a radius estimate (finalize_model), ~200 ms under ASan
  // for the 10^4-point seeds, which would leave the parser itself 3 executions a second. Larger declared counts
  // take the max_vertices path, which is fuzzed too.
  hvs::ModelLoadOptions o;
  o.max_vertices = 2048;
  const hvs::Result<hvs::Model> m = hvs::load_pcd(file.write(data, size), o);
  if (m) hvs::fuzz::check_model(*m);
  return 0;
}
