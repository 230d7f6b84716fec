// libFuzzer target: PCD, ascii, binary and binary_compressed (LZF).
#include "core/model_io.hpp"
#include "fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static hvs::fuzz::InputFile file("input.pcd");
  const hvs::Result<hvs::Model> m = hvs::load_pcd(file.write(data, size));
  if (m) hvs::fuzz::check_model(*m);
  return 0;
}
