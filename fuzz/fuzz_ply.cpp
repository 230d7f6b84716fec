// libFuzzer target: PLY, ASCII and binary (little and big endian), read as a BOP model (millimetres).
#include "core/model_io.hpp"
#include "fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static hvs::fuzz::InputFile file("input.ply");
  hvs::ModelLoadOptions o;
  o.units = hvs::LengthUnit::Millimetre;
  const hvs::Result<hvs::Model> m = hvs::load_ply(file.write(data, size), o);
  if (m) hvs::fuzz::check_model(*m);
  return 0;
}
