// libFuzzer target: glTF 2.0, both .gltf (JSON text) and .glb (binary); load_gltf picks by the 'glTF' magic.
//
// Besides crashes it looks for escapes (core/file_access.hpp). The input lies in <dir>/model/; beside it are
// files whose floats carry a marker value, so that a model built from them shows it in its vertices:
//   <dir>/secret.bin           outside the model's folder, float 7777: never readable
//   <dir>/model/inside.bin     inside it, float 3333: readable from the file, never from the bytes (upload) path
//   <dir>/model/link.bin       a symlink to ../secret.bin;  <dir>/model/fifo.bin  a FIFO (must not block)
// The dictionary has these names and uri forms (../, /, %2e%2e/, file:, data:).
#include <sys/stat.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/model_io.hpp"
#include "fuzz/fuzz_input.hpp"

namespace {

void write_marker(const std::string& path, float value) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  for (int i = 0; i < 1024; ++i) std::fwrite(&value, sizeof value, 1, f);
  std::fclose(f);
}

struct Files {
  hvs::fuzz::InputFile input{"model/input.gltf"};
  Files() {
    const std::string d = input.dir();
    write_marker(d + "/secret.bin", 7777.f);
    write_marker(d + "/model/inside.bin", 3333.f);
    std::error_code ec;
    std::filesystem::create_symlink("../secret.bin", d + "/model/link.bin", ec);
    ::mkfifo((d + "/model/fifo.bin").c_str(), 0600);
  }
};

bool shows(const hvs::Model& m, float marker) {
  for (const auto& p : m.positions)
    for (int a = 0; a < 3; ++a)
      if (std::abs(p[a]) == marker) return true;
  return false;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static Files files;
  const hvs::Result<hvs::Model> m = hvs::load_gltf(files.input.write(data, size));
  if (m) {
    hvs::fuzz::check_model(*m);
    if (shows(*m, 7777.f)) std::abort();  // read a file outside the model's folder
  }
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const bool glb = size >= 4 && bytes.compare(0, 4, "glTF") == 0;
  const hvs::Result<hvs::Model> u = hvs::load_model_bytes(bytes, glb ? "glb" : "gltf", "upload");
  if (u) {
    hvs::fuzz::check_model(*u);
    if (shows(*u, 7777.f) || shows(*u, 3333.f)) std::abort();  // bytes from the network read a file
  }
  return 0;
}
