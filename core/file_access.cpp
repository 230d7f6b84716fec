// Confined reads of the files that model files name (core/file_access.hpp), and the bounded whole-file read
// that every loader uses (core/loader_util.hpp).
#include "core/file_access.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "core/loader_util.hpp"

namespace hvs {
namespace fs = std::filesystem;
namespace {

/// Opens `path` read-only without blocking (a FIFO would otherwise wait for a writer) and reads it whole when it is
/// a regular file of at most max_bytes. Errors start with `what`.
Result<std::string> read_regular_file(const std::string& path, uint64_t max_bytes, bool no_follow,
                                      const std::string& what) {
  const int flags = O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY | (no_follow ? O_NOFOLLOW : 0);
  const int fd = ::open(path.c_str(), flags);
  if (fd < 0) {
    const int e = errno;
    if (e == ENOENT || e == ENOTDIR) return Error{what + ": file does not exist"};
    if (e == ELOOP) return Error{what + ": is a symbolic link"};
    return Error{what + ": cannot open the file for reading (" + std::strerror(e) + ")"};
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) return Error{what + ": cannot determine the file size (" + std::strerror(errno) + ")"};
  if (S_ISDIR(st.st_mode)) return Error{what + ": is a directory, not a file"};
  if (!S_ISREG(st.st_mode)) return Error{what + ": is not a regular file (a FIFO, device or socket)"};
  const uint64_t size = static_cast<uint64_t>(st.st_size);
  if (size > max_bytes)
    return Error{what + ": file is " + std::to_string(size) + " bytes, more than the limit of " +
                 std::to_string(max_bytes)};
  std::string bytes(static_cast<size_t>(size), '\0');
  size_t got = 0;
  while (got < bytes.size()) {
    const ssize_t n = ::read(fd, bytes.data() + got, bytes.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return Error{what + ": read error after " + std::to_string(got) + " bytes"};
    got += static_cast<size_t>(n);
  }
  return bytes;
}

/// Is `inner` (canonical) `outer` (canonical) itself or below it? Compared by path components, so that
/// "/models-evil" is not inside "/models".
bool is_within(const fs::path& outer, const fs::path& inner) {
  auto o = outer.begin(), i = inner.begin();
  for (; o != outer.end(); ++o, ++i) {
    if (o->empty()) continue;  // a trailing separator
    if (i == inner.end() || *o != *i) return false;
  }
  return true;
}

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

std::string percent_decode(const std::string& uri) {
  std::string out;
  out.reserve(uri.size());
  for (size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size()) {
      const int hi = hex_value(uri[i + 1]), lo = hex_value(uri[i + 2]);
      if (hi >= 0 && lo >= 0) {
        out += static_cast<char>(hi * 16 + lo);
        i += 2;
        continue;
      }
    }
    out += uri[i];
  }
  return out;
}

bool has_uri_scheme(const std::string& name) {
  if (name.empty() || !std::isalpha(static_cast<unsigned char>(name[0]))) return false;
  for (size_t i = 1; i < name.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(name[i]);
    if (c == ':') return true;
    if (!(std::isalnum(c) || c == '+' || c == '-' || c == '.')) return false;
  }
  return false;
}

Result<std::string> confined_path(const std::string& dir, const std::string& name) {
  const std::string what = "'" + (name.size() > 80 ? name.substr(0, 80) + "..." : name) + "'";
  if (name.empty()) return Error{"an empty file name"};
  if (name.find('\0') != std::string::npos) return Error{what + " contains a NUL byte"};
  if (has_uri_scheme(name))
    return Error{what + " is a URI with a scheme (" + name.substr(0, name.find(':') + 1) +
                 "); only file names relative to the model's folder are read"};
  if (name.front() == '/' || name.front() == '\\')
    return Error{what + " is an absolute path; only file names relative to the model's folder are read"};
  std::error_code ec;
  const fs::path base = fs::canonical(dir.empty() ? fs::path(".") : fs::path(dir), ec);
  if (ec) return Error{what + ": the model's folder cannot be resolved"};
  // Lexically first: a name that climbs out is refused whether or not its target exists (no existence probe).
  const fs::path joined = (base / name).lexically_normal();
  if (!is_within(base, joined)) return Error{what + " leads out of the model's folder"};
  const fs::path target = fs::canonical(joined, ec);
  if (ec) return Error{what + ": file does not exist (next to the model)"};
  if (!is_within(base, target)) return Error{what + " leads out of the model's folder (through a symbolic link)"};
  const fs::file_status st = fs::status(target, ec);
  if (ec) return Error{what + ": cannot be examined"};
  if (fs::is_directory(st)) return Error{what + " is a folder, not a file"};
  if (!fs::is_regular_file(st)) return Error{what + " is not a regular file (a FIFO, device or socket)"};
  return target.string();
}

Result<std::string> read_confined_file(const std::string& dir, const std::string& name, uint64_t max_bytes) {
  Result<std::string> path = confined_path(dir, name);
  if (!path) return path.error();
  // The canonical path has no symlink in it; O_NOFOLLOW refuses one swapped in since the check.
  return read_regular_file(*path, max_bytes, true, "'" + (name.size() > 80 ? name.substr(0, 80) + "..." : name) + "'");
}

namespace detail {

Result<std::string> read_file_bytes(const std::string& path, uint64_t max_bytes) {
  return read_regular_file(path, max_bytes, false, path);
}

bool file_exists(const std::string& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

}  // namespace detail
}  // namespace hvs
