#include "server/model_store.hpp"

#include <openssl/evp.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/loader_util.hpp"
#include "core/model_files.hpp"
#include "verify/sites.hpp"

namespace fs = std::filesystem;

namespace hvs::server {
namespace {


/// Builds a set from loaded models: sites for photometric models without them, then the render library.
Result<std::shared_ptr<ModelSet>> make_set(std::map<int, StoredModel> models, uint64_t version) {
  std::vector<Model> list;
  for (auto& [id, m] : models) list.push_back(m.model);
  if (auto n = prepare_models_for_verification(list); !n) return n.error();
  auto set = std::make_shared<ModelSet>();
  set->version = version;
  for (Model& m : list) {
    StoredModel& s = models.at(m.id);
    s.model = std::move(m);
    s.site_names.clear();
    for (const CorrelationSite& c : s.model.sites) s.site_names.push_back(c.name);
    if (Status st = set->library.add(s.model); !st) return Error{s.path + ": " + st.message()};
  }
  set->library.prepare_solids();  // at load, not in the first request that checks a collision
  set->models = std::move(models);
  return set;
}

}  // namespace

std::string sha256_hex(const std::string& bytes) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(bytes.data(), bytes.size(), md, &len, EVP_sha256(), nullptr);
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned i = 0; i < len; ++i) out += {hex[md[i] >> 4], hex[md[i] & 15]};
  return out;
}

Result<std::unique_ptr<ModelStore>> ModelStore::open(const std::string& dir, const ModelStoreParams& params) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) return Error{"--models " + dir + ": not a usable folder" + (ec ? ": " + ec.message() : "")};
  auto store = std::unique_ptr<ModelStore>(new ModelStore);
  store->dir_ = dir;
  store->params_ = params;
  std::map<int, StoredModel> models;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir, ec)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const fs::path& p : files) {
    const auto name = parse_model_file_name(p.filename().string());  // obj_XXXXXX.{ply,glb,gltf}
    if (!name) continue;
    const int id = name->obj_id;
    const std::string format = model_format_name(name->format);
    if (models.count(id)) {
      store->load_errors_.push_back(p.string() + ": obj_id " + std::to_string(id) + " already loaded from " +
                                    models.at(id).path + "; ignored");
      continue;
    }
    auto bytes = detail::read_file_bytes(p.string(), params.max_model_bytes);
    if (!bytes) {
      store->load_errors_.push_back(bytes.message());
      continue;
    }
    auto m = load_model_file(p.string(), id);
    if (!m) {
      store->load_errors_.push_back(m.message());
      continue;
    }
    StoredModel s;
    s.model = std::move(*m);
    s.path = p.string();
    s.format = format;
    s.sha256 = sha256_hex(*bytes);
    s.bytes = bytes->size();
    if (format == "glb") s.glb = std::make_shared<const std::string>(std::move(*bytes));
    models.emplace(id, std::move(s));
  }
  auto set = make_set(std::move(models), 1);
  if (!set) return set.error();
  store->current_ = std::move(*set);
  return store;
}

std::string ModelStore::without_folder(std::string message) const {
  for (const std::string& dir : {fs::path(dir_).string() + "/", fs::path(dir_).string()})
    for (size_t at; !dir.empty() && (at = message.find(dir)) != std::string::npos;) message.erase(at, dir.size());
  return message;
}

std::shared_ptr<const ModelSet> ModelStore::current() const {
  std::lock_guard lock(mutex_);
  return current_;
}

Result<StoredModel> ModelStore::add(int id, const std::string& format, const std::string& bytes) {
  if (format != "ply" && format != "glb") return Error{"format must be \"ply\" or \"glb\", got \"" + format + "\""};
  if (bytes.empty()) return Error{"the model file is empty"};
  if (bytes.size() > params_.max_model_bytes)
    return Error{"the model file has " + std::to_string(bytes.size()) + " bytes; the limit is " +
                 std::to_string(params_.max_model_bytes)};
  std::lock_guard one(add_mutex_);
  const std::string stem = model_file_stem(id);
  // Loaded from the bytes themselves, self-contained (core/file_access.hpp): an upload names no file of the server's,
  // and its errors name "upload", never a server path. Nothing is written before it has loaded.
  const ModelFormat fmt = *model_format_of(format);
  ModelLoadOptions o;
  o.max_file_bytes = params_.max_model_bytes;
  auto m = load_model_file_bytes(bytes, fmt, id, "upload", o);
  if (!m) return Error{m.message(), ErrorCode::InvalidArgument};
  const fs::path final_path = fs::path(dir_) / model_file_name(id, fmt);
  const fs::path tmp = fs::path(dir_) / (".upload_" + final_path.filename().string());
  std::map<int, StoredModel> models = current()->models;
  StoredModel s;
  s.model = std::move(*m);
  s.path = final_path.string();
  s.format = format;
  s.sha256 = sha256_hex(bytes);
  s.bytes = bytes.size();
  if (format == "glb") s.glb = std::make_shared<const std::string>(bytes);
  models[id] = std::move(s);
  auto set = make_set(std::move(models), current()->version + 1);
  if (!set) return Error{without_folder(set.message())};
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      return Error{stem + ": the server cannot store the model (write error in its models folder)", ErrorCode::Io};
    }
  }
  std::error_code ec;
  fs::rename(tmp, final_path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    return Error{stem + ": the server cannot store the model (" + ec.message() + ")", ErrorCode::Io};
  }
  for (ModelFormat f : {ModelFormat::Ply, ModelFormat::Glb, ModelFormat::Gltf}) {  // what it replaces, in another format
    const fs::path other = fs::path(dir_) / model_file_name(id, f);
    if (other != final_path) fs::remove(other, ec);
  }
  StoredModel result = (*set)->models.at(id);
  std::lock_guard lock(mutex_);
  current_ = std::move(*set);
  return result;
}

}  // namespace hvs::server
