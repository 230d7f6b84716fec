// The server process of bench_serve (bench/serve_process.hpp).
#include "bench/serve_process.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

namespace hvs::bench {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
}  // namespace

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

/// The words of a command line: split at blanks, with '...' and "..." quoting ('' is an empty word).
std::vector<std::string> shell_words(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  bool word = false;
  char quote = 0;
  for (char c : s) {
    if (quote) {
      if (c == quote) quote = 0;
      else cur += c;
    } else if (c == '\'' || c == '"') {
      quote = c, word = true;
    } else if (c == ' ' || c == '\t' || c == '\n') {
      if (word) out.push_back(cur);
      cur.clear(), word = false;
    } else {
      cur += c, word = true;
    }
  }
  if (word) out.push_back(cur);
  return out;
}

/// VmRSS and VmHWM of a process [kB]; 0 when unreadable.
std::pair<long, long> rss_kb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  long rss = 0, hwm = 0;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) rss = std::atol(line.c_str() + 6);
    if (line.rfind("VmHWM:", 0) == 0) hwm = std::atol(line.c_str() + 6);
  }
  return {rss, hwm};
}

bool spawn_server(const std::string& spawn, const std::string& hvs_bin, Spawned& s, std::string& backend) {
  std::vector<std::string> words = shell_words(spawn);
  if (!words.empty() && (words[0] == "hvs" || words[0] == "build/app/hvs")) words[0] = hvs_bin;
  if (!words.empty() && words[0] == "serve") words.insert(words.begin(), hvs_bin);
  if (words.size() < 2 || words[1] != "serve") {
    std::fprintf(stderr, "bench_serve: --spawn must be \"hvs serve ARGS...\"\n");
    return false;
  }
  std::string host = "127.0.0.1";
  bool listen = false;
  for (size_t i = 0; i + 1 < words.size(); ++i) {
    if (words[i] == "--listen") {
      listen = true;
      host = words[i + 1].substr(0, words[i + 1].rfind(':'));
    }
    if (words[i] == "--backend") backend = words[i + 1];
    if (words[i] == "--port-file") s.port_file = words[i + 1];
  }
  if (!listen) words.insert(words.end(), {"--listen", "127.0.0.1:0"});
  char tmpl[] = "/tmp/bench_serve_XXXXXX";
  const int fd = mkstemp(tmpl);
  if (fd < 0) return std::perror("mkstemp"), false;
  close(fd);
  s.log = std::string(tmpl) + ".log";
  fs::remove(tmpl);
  if (s.port_file.empty()) {
    s.port_file = std::string(tmpl) + ".port";
    words.insert(words.end(), {"--port-file", s.port_file});
  }
  fs::remove(s.port_file);
  std::string cmd;
  for (const auto& w : words) cmd += (cmd.empty() ? "" : " ") + (w.empty() ? std::string("''") : w);
  std::printf("server: %s\nserver log: %s\n", cmd.c_str(), s.log.c_str());
  std::fflush(stdout);
  s.pid = fork();
  if (s.pid < 0) return std::perror("fork"), false;
  if (s.pid == 0) {
    const int lfd = open(s.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (lfd >= 0) dup2(lfd, 1), dup2(lfd, 2);
    std::vector<char*> argv;
    for (auto& w : words) argv.push_back(w.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    std::perror("execv");
    _exit(127);
  }
  const auto t0 = Clock::now();
  while (seconds_since(t0) < 180) {
    int st = 0;
    if (waitpid(s.pid, &st, WNOHANG) == s.pid) {
      std::fprintf(stderr, "bench_serve: the server exited before serving (status %d); see %s\n", st, s.log.c_str());
      s.pid = 0;
      return false;
    }
    std::ifstream in(s.port_file);
    int port = 0;
    if (in >> port && port > 0) {
      s.target = host + ":" + std::to_string(port);
      std::printf("server: pid %d serving on %s after %.2f s\n", static_cast<int>(s.pid), s.target.c_str(),
                  seconds_since(t0));
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::fprintf(stderr, "bench_serve: no port file after 180 s\n");
  return false;
}

/// SIGTERM, then the exit status (or -1 after 60 s, when it is killed).
int stop_server(Spawned& s, double& stop_s) {
  if (!s.pid) return -1;
  const auto t0 = Clock::now();
  kill(s.pid, SIGTERM);
  int st = 0;
  while (seconds_since(t0) < 60) {
    if (waitpid(s.pid, &st, WNOHANG) == s.pid) {
      stop_s = seconds_since(t0);
      s.pid = 0;
      return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(s.pid, SIGKILL);
  waitpid(s.pid, &st, 0);
  stop_s = seconds_since(t0);
  s.pid = 0;
  return -1;
}

}  // namespace hvs::bench
