#pragma once
// Running the `hvs` binary (HVS_CLI) from a test, as a user would, and scratch folders for its output.
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace hvs::test {

struct CliRun {
  int code = -1;
  std::string output;  ///< stdout + stderr
};

/// Runs a shell command and collects its output (stdout + stderr) and exit code.
inline CliRun run_command(const std::string& command) {
  CliRun r;
  const std::string cmd = command + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

#ifdef HVS_CLI
/// Runs `hvs ARGS` through the shell and collects its output and exit code.
inline CliRun run_cli(const std::string& args) { return run_command(std::string(HVS_CLI) + " " + args); }
#endif

/// The Khronos glTF validator on a file (tools/node/validate_gltf.mjs; scripts/setup.sh installs it).
inline CliRun validate_gltf(const std::string& file) {
  return run_command("node " + std::string(HVS_SOURCE_DIR) + "/tools/node/validate_gltf.mjs '" + file + "'");
}

/// The rows of a results CSV without the time column (what must agree between server and batch CLI).
inline std::vector<std::string> rows_without_time(const std::filesystem::path& csv) {
  std::ifstream in(csv);
  std::vector<std::string> out;
  std::string line;
  while (std::getline(in, line)) out.push_back(line.substr(0, line.rfind(',')));
  return out;
}

/// A fresh, empty folder under the system temp dir, unique per process.
inline std::filesystem::path temp_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("hvs_test_" + name + "_" + std::to_string(getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace hvs::test
