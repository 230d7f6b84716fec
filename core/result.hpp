#pragma once
// Errors as values: Result<T> holds either a T or an Error with a readable message.
#include <string>
#include <utility>
#include <variant>

namespace hvs {

/// What kind of failure an Error is, so that callers (the service's status codes, exit codes, retries) decide
/// without reading the message.
enum class ErrorCode {
  Internal,           ///< a bug or an unexpected failure of a library (the default)
  InvalidArgument,    ///< the input is wrong: a malformed file or request, a bad setting, an impossible frame
  NotFound,           ///< a file, model or world that is not there
  ResourceExhausted,  ///< a limit: too many pixels, hypotheses, bytes; out of memory
  DeviceLost,         ///< the GPU (Vulkan device) is gone; retry on another machine
  Io,                 ///< reading or writing a file failed
};

/// "internal", "invalid_argument", "not_found", "resource_exhausted", "device_lost", "io".
inline const char* error_code_name(ErrorCode c) {
  switch (c) {
    case ErrorCode::Internal: return "internal";
    case ErrorCode::InvalidArgument: return "invalid_argument";
    case ErrorCode::NotFound: return "not_found";
    case ErrorCode::ResourceExhausted: return "resource_exhausted";
    case ErrorCode::DeviceLost: return "device_lost";
    case ErrorCode::Io: return "io";
  }
  return "internal";
}

/// What went wrong, in words a user can act on (names the file, row or field), and its kind.
struct Error {
  std::string message;
  ErrorCode code = ErrorCode::Internal;
};

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}            // NOLINT: implicit by design
  Result(Error error) : v_(std::move(error)) {}        // NOLINT: implicit by design

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }

  T& value() & { return std::get<0>(v_); }
  const T& value() const& { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

  const Error& error() const { return std::get<1>(v_); }
  const std::string& message() const { return error().message; }

 private:
  std::variant<T, Error> v_;
};

/// Result of an operation that returns nothing on success.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT
  static Status Ok() { return {}; }
  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const Error& error() const { return error_; }
  const std::string& message() const { return error_.message; }

 private:
  Error error_;
  bool ok_ = true;
};

}  // namespace hvs
