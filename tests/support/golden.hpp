#pragma once
// Golden-image tests: a picture the project draws (an overlay, a depth-error map) compared pixel by pixel with
// the approved one in tests/golden/. On a difference the test fails, names how many pixels differ and where, and
// leaves the new picture and a difference image in build/test-artifacts/golden/. To accept a change on purpose:
//
//   scripts/approve_goldens.sh      (runs the golden tests with HVS_APPROVE_GOLDENS=1: the goldens are rewritten)
//
// then look at the new files (git diff shows them) and commit them.
#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/bop.hpp"

namespace hvs::test {

struct GoldenCheck {
  bool ok = false;
  long differing = 0;       ///< pixels that differ
  int first_u = -1, first_v = -1;
  std::string message;      ///< what happened, for the test's failure output
};

/// Where the goldens live: $HVS_GOLDEN_DIR, else the source tree's tests/golden.
inline std::string golden_dir() {
  const char* d = std::getenv("HVS_GOLDEN_DIR");
  return d && *d ? d : std::string(HVS_SOURCE_DIR) + "/tests/golden";
}

inline bool approving() {
  const char* a = std::getenv("HVS_APPROVE_GOLDENS");
  return a && std::string(a) == "1";
}

/// Compares `actual` with golden_dir()/name.png (RGB, exact). With HVS_APPROVE_GOLDENS=1 the golden is written
/// instead and the check passes.
inline GoldenCheck check_golden(const ColorImage& actual, const std::string& name) {
  namespace fs = std::filesystem;
  GoldenCheck r;
  const std::string path = golden_dir() + "/" + name + ".png";
  if (approving()) {
    fs::create_directories(golden_dir());
    Status s = write_color_png(path, actual);
    r.ok = s.ok();
    r.message = s ? "approved: " + path : s.message();
    return r;
  }
  auto golden = read_color_image(path);
  const fs::path artifacts = fs::path(HVS_BINARY_DIR) / "test-artifacts" / "golden";
  auto keep = [&] {
    std::error_code ec;
    fs::create_directories(artifacts, ec);
    (void)write_color_png((artifacts / (name + ".actual.png")).string(), actual);
  };
  if (!golden) {
    keep();
    r.message = path + ": no golden (" + golden.message() + "); run scripts/approve_goldens.sh to make it";
    return r;
  }
  if (golden->width != actual.width || golden->height != actual.height) {
    keep();
    r.message = name + ": the picture is " + std::to_string(actual.width) + "x" + std::to_string(actual.height) +
                ", the golden " + std::to_string(golden->width) + "x" + std::to_string(golden->height);
    return r;
  }
  ColorImage diff(actual.width, actual.height);
  for (int v = 0; v < actual.height; ++v)
    for (int u = 0; u < actual.width; ++u) {
      const Rgb8 a = actual.at(u, v), g = golden->at(u, v);
      if (a == g) {
        diff.at(u, v) = Rgb8{static_cast<uint8_t>(g.r / 4), static_cast<uint8_t>(g.g / 4), static_cast<uint8_t>(g.b / 4)};
        continue;
      }
      diff.at(u, v) = Rgb8{255, 0, 255};
      if (r.differing++ == 0) r.first_u = u, r.first_v = v;
    }
  r.ok = r.differing == 0;
  if (!r.ok) {
    keep();
    (void)write_color_png((artifacts / (name + ".diff.png")).string(), diff);
    r.message = name + ": " + std::to_string(r.differing) + " pixel(s) differ from " + path + ", the first at (" +
                std::to_string(r.first_u) + ", " + std::to_string(r.first_v) + "); the new picture and the difference " +
                "are in " + artifacts.string() + "; run scripts/approve_goldens.sh if the change is meant";
  }
  return r;
}

}  // namespace hvs::test
