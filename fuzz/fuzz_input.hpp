#pragma once
// Shared by the fuzz targets: the model and BOP readers take paths, so each input is written to a file in
// /dev/shm (memory, no disk I/O) before the reader runs. One folder per process: parallel jobs do not collide.
#include <fcntl.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/model.hpp"

namespace hvs::fuzz {

class InputFile {
 public:
  /// `name` is the file name the reader sees (its extension matters to some readers).
  explicit InputFile(const std::string& name) {
    const char* base = std::filesystem::is_directory("/dev/shm") ? "/dev/shm" : "/tmp";
    dir_ = std::string(base) + "/hvs-fuzz-" + std::to_string(::getpid());
    path_ = dir_ + "/" + name;
    std::filesystem::create_directories(std::filesystem::path(path_).parent_path());
  }
  ~InputFile() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  /// The process's own folder (the input may lie in a subfolder of it).
  const std::string& dir() const { return dir_; }

  /// Replaces the file's contents with the input; returns its path.
  const std::string& write(const uint8_t* data, size_t size) {
    const int fd = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (fd < 0) std::abort();  // the harness itself is broken, not the code under test
    size_t done = 0;
    while (done < size) {
      const ssize_t n = ::write(fd, data + done, size - done);
      if (n <= 0) std::abort();
      done += static_cast<size_t>(n);
    }
    ::close(fd);
    return path_;
  }

 private:
  std::string dir_, path_;
};

/// A loaded model must keep the promises of core/model.hpp; a broken one is a bug even without a crash.
inline void check_model(const Model& m) {
  const size_t n = m.positions.size();
  bool ok = n > 0 && (m.normals.empty() || m.normals.size() == n) && (m.colors.empty() || m.colors.size() == n) &&
            (m.uvs.empty() || m.uvs.size() == n) && m.indices.size() % 3 == 0;
  for (uint32_t i : m.indices) ok = ok && i < n;
  for (const auto& p : m.positions) ok = ok && p.allFinite();
  if (!ok) std::abort();
}

}  // namespace hvs::fuzz
