#pragma once
// The server's models: a folder of BOP model files (obj_XXXXXX.ply in millimetres, or .glb/.gltf in metres),
// loaded once, prepared for verification (correlation sites) and kept as an immutable ModelSet. An upload
// writes the file into the folder and publishes a new set; requests in flight keep the set they started with.
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/model.hpp"
#include "render/render_model.hpp"

namespace hvs::server {

struct StoredModel {
  Model model;
  std::string path;     ///< file in the models folder
  std::string format;   ///< "ply" | "glb" | "gltf"
  std::string sha256;   ///< hex digest of the file
  uint64_t bytes = 0;   ///< file size
  std::vector<std::string> site_names;
  /// The file itself when it is a .glb (what the web view serves): kept in memory, so a file that changes or
  /// disappears on disk while served changes nothing until it is uploaded again or the server restarts.
  std::shared_ptr<const std::string> glb;
};

/// One immutable generation of the models. `library` is what the device caches (meshes uploaded once per set).
struct ModelSet {
  uint64_t version = 0;
  std::map<int, StoredModel> models;
  RenderModelLibrary library;
  const StoredModel* find(int id) const {
    auto it = models.find(id);
    return it == models.end() ? nullptr : &it->second;
  }
};

struct ModelStoreParams {
  uint64_t max_model_bytes = uint64_t{256} << 20;  ///< largest model file accepted by an upload
};

class ModelStore {
 public:
  /// Loads every obj_XXXXXX.{ply,glb,gltf} of `dir` (created when missing). Files that fail to load are
  /// reported in `load_errors` and left out; the folder itself must be usable.
  static Result<std::unique_ptr<ModelStore>> open(const std::string& dir, const ModelStoreParams& params = {});

  std::shared_ptr<const ModelSet> current() const;
  const std::vector<std::string>& load_errors() const { return load_errors_; }
  const std::string& dir() const { return dir_; }

  /// Validates `bytes` as a model file of `format` ("ply": BOP, millimetres; "glb": metres) by loading it from
  /// memory, self-contained (load_model_bytes: an external uri or TextureFile is refused), then stores it as
  /// obj_XXXXXX.<format> (replacing any file of that id) and publishes a new set. The folder and the set stay
  /// untouched when anything fails, and no error names a server path. Thread-safe.
  Result<StoredModel> add(int id, const std::string& format, const std::string& bytes);

 private:
  std::string without_folder(std::string message) const;  ///< the models folder taken out of a message

  std::string dir_;
  ModelStoreParams params_;
  std::vector<std::string> load_errors_;
  mutable std::mutex mutex_;
  std::shared_ptr<const ModelSet> current_;
  std::mutex add_mutex_;  // one upload at a time
};

/// Hex SHA-256 of bytes.
std::string sha256_hex(const std::string& bytes);

}  // namespace hvs::server
