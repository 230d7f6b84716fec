#pragma once
// Helpers shared by the core/ tests: paths into the shared data, temporary folders, file edits.
#include <filesystem>
#include <string>

namespace hvs::test {

/// HVS_SHARED_DATA + "/" + rel.
std::string data(const std::string& rel);

/// A fresh folder under the system temp dir, removed with its contents on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

std::string read_bytes(const std::string& path);
void write_bytes(const std::string& path, const std::string& bytes);
/// Writes the first `fraction` of `src`'s bytes to `dst` (a truncated copy).
void write_truncated(const std::string& src, const std::string& dst, double fraction);
/// Copy of `src` with the first occurrence of `from` replaced by `to` (fails the test if absent).
void write_replaced(const std::string& src, const std::string& dst, const std::string& from, const std::string& to);

}  // namespace hvs::test
