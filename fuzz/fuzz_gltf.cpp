// libFuzzer target: glTF 2.0, both .gltf (JSON text) and .glb (binary); load_gltf picks by the 'glTF' magic.
#include "core/model_io.hpp"
#include "fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static hvs::fuzz::InputFile file("input.gltf");
  const hvs::Result<hvs::Model> m = hvs::load_gltf(file.write(data, size));
  if (m) hvs::fuzz::check_model(*m);
  return 0;
}
