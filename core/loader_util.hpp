#pragma once
// Internal to core/: helpers shared by the model loaders. Not part of the public API.
#include <cstdint>
#include <exception>
#include <new>
#include <string>
#include <vector>

#include "core/model.hpp"
#include "core/model_io.hpp"

namespace hvs::detail {

/// Runs f() and turns any exception escaping it (std::bad_alloc from a huge but well-formed file, a
/// third-party throw) into an Error naming `what`: no exception leaves a core entry point.
template <typename F>
auto guarded(const std::string& what, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const std::bad_alloc&) {
    return Error{what + ": out of memory"};
  } catch (const std::exception& e) {
    return Error{what + ": " + e.what()};
  } catch (...) {
    return Error{what + ": unknown exception"};
  }
}

/// Whole file as bytes; errors name the path. Refuses files larger than max_bytes.
Result<std::string> read_file_bytes(const std::string& path, uint64_t max_bytes = uint64_t{1} << 34);
bool file_exists(const std::string& path);
/// "dir/obj_000005.ply" -> "obj_000005"; "dir/obj_000005.ply" -> "dir" for directory_of.
std::string file_stem(const std::string& path);
std::string directory_of(const std::string& path);
/// Lower-case extension with the dot (".ply"), empty when none.
std::string lower_extension(const std::string& path);

/// Metres per file unit.
inline double unit_scale(LengthUnit u) { return u == LengthUnit::Millimetre ? 1e-3 : 1.0; }

/// Linear [0,1] -> 8-bit sRGB (clamped), and back.
uint8_t linear_to_srgb8(double linear);
double srgb8_to_linear(uint8_t srgb);
/// [0,1] -> 0..255 without a transfer function (alpha), clamped.
uint8_t unorm_to_u8(double v);

/// Correlation sites from `<model_path>.sites.json` ({"sites":[{"position":[..],"normal":[..],"name":".."}]}),
/// positions in file units scaled by `scale` to metres. Empty when the sidecar does not exist.
Result<std::vector<CorrelationSite>> read_sites_sidecar(const std::string& model_path, double scale);
/// Checks one site (finite, non-zero normal) and normalises its normal; `what` names it in errors.
Status check_site(CorrelationSite& site, const std::string& what);

/// Splits vertices so that per-corner texture coordinates (2 per index, v up as in PLY/OBJ) become vertex
/// uvs (v down): one vertex per distinct (vertex, uv) pair. Normals and colours are copied along.
void split_corner_uvs(Model& model, const std::vector<float>& corner_uv);

/// Fills id, name (file stem when options.name is empty) and source_path.
void set_identity(Model& model, const std::string& path, const ModelLoadOptions& options);

/// 8-bit image file (PNG/JPEG, via OpenCV) as RGBA8; grey and RGB get alpha 255. Used for PLY TextureFile.
Result<Image<Rgba8>> read_rgba_image(const std::string& path);
/// The same from the file's bytes; `what` names it in errors.
Result<Image<Rgba8>> decode_rgba_image(const std::string& bytes, const std::string& what);

/// The loaders on bytes held in memory (load_model_bytes): `name` stands for the file in errors, and the model is
/// self-contained (ExternalFiles::None): no external file, no sites sidecar.
Result<Model> load_gltf_bytes(const std::string& bytes, const std::string& name, const ModelLoadOptions& options);
Result<Model> load_ply_bytes(const std::string& bytes, const std::string& name, const ModelLoadOptions& options);

}  // namespace hvs::detail
