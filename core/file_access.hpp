#pragma once
// Reading the files that other files name: a glTF buffer or image uri, a PLY `comment TextureFile`.
//
// The rules (HARDENING.md, "Paths a file or a request names"):
//  - bytes that came over the network (ExternalFiles::None) are self-contained: nothing is read besides them;
//  - a file on disk (ExternalFiles::SameFolder) may name files in its own folder or below it only: a relative
//    name without a URI scheme, whose canonical path (every symlink and ".." resolved) lies inside the canonical
//    path of the referring file's folder, and which is a regular file (no FIFO, device, socket or folder) of at
//    most the loader's size bound.
// Errors say what the name is and why it is refused; they never name a resolved server path, so that a refusal
// tells nothing about files outside the folder.
#include <cstdint>
#include <string>

#include "core/result.hpp"

namespace hvs {

/// Where a model file's external buffers, images and textures may come from.
enum class ExternalFiles {
  SameFolder,  ///< files on disk: the referring file's folder (and its subfolders), see above
  None,        ///< bytes sent over the network: only what the bytes hold (GLB BIN chunk, data: URIs)
};

/// RFC 3986 percent-decoding ("%2e%2e/x" -> "../x"), as tinygltf applies to a uri before it opens the file.
/// Malformed escapes ("%zz", a trailing "%") are kept as they are.
std::string percent_decode(const std::string& uri);

/// True when `name` starts with a URI scheme ("file:", "http:", "data:", "C:"): RFC 3986's
/// ALPHA *( ALPHA / DIGIT / "+" / "-" / "." ) followed by ':' before any '/'.
bool has_uri_scheme(const std::string& name);

/// Checks `name` (already decoded), as written in a file that lies in folder `dir`, against the SameFolder rules
/// and returns the canonical path of the file it names. The error names `name` only ("'../x.bin' leads out of the
/// model's folder"), never the folder.
Result<std::string> confined_path(const std::string& dir, const std::string& name);

/// confined_path(), then the file's bytes: opened without following a final symlink and without blocking (a FIFO
/// swapped in after the check is refused, not waited on), checked to be a regular file of at most max_bytes.
Result<std::string> read_confined_file(const std::string& dir, const std::string& name, uint64_t max_bytes);

}  // namespace hvs
