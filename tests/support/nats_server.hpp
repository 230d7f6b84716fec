#pragma once
// A nats-server (Debian's, JetStream on, file storage in a given folder) on a loopback port for the queue
// tests, started, killed and restarted by the tests themselves; and a background process with its log.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace hvs::test {

namespace fs = std::filesystem;

inline int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  close(fd);
  return ntohs(a.sin_port);
}

inline bool accepts(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const bool ok = connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  close(fd);
  return ok;
}

/// A nats-server with JetStream on a loopback port, its store in `store`.
class NatsServer {
 public:
  /// `config`: a configuration file (-c), or "" for none; its $VARIABLES come from the environment.
  NatsServer(int port, const fs::path& store, const std::string& config = "")
      : port_(port), store_(store), config_(config) {
    start();
  }
  ~NatsServer() { stop(SIGTERM); }
  void start() {
    const std::string bin = fs::exists("/usr/sbin/nats-server") ? "/usr/sbin/nats-server" : "nats-server";
    const std::string port = std::to_string(port_), dir = store_.string();
    std::vector<std::string> args = {bin, "-js", "-a", "127.0.0.1", "-p", port, "-l", dir + "/nats.log"};
    if (config_.empty()) {  // the store, and frames up to 32 MB as deploy/nats/hub.conf allows
      const std::string conf = dir + "/nats.conf";
      std::ofstream(conf) << "max_payload: 32MB\njetstream { store_dir: \"" << dir << "\" }\n";
      args.insert(args.end(), {"-c", conf});
    } else {
      args.insert(args.end(), {"-c", config_});  // its store_dir: $HVS_NATS_STORE
    }
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ASSERT_EQ(posix_spawnp(&pid_, bin.c_str(), nullptr, nullptr, argv.data(), environ), 0) << "cannot start " << bin;
    for (int i = 0; i < 100 && !accepts(port_); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ASSERT_TRUE(accepts(port_)) << "nats-server did not listen on port " << port_;
  }
  void stop(int signal) {
    if (pid_ <= 0) return;
    kill(pid_, signal);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }
  std::string url() const { return "nats://127.0.0.1:" + std::to_string(port_); }

 private:
  int port_;
  fs::path store_;
  std::string config_;
  pid_t pid_ = -1;
};

/// A shell command running in the background (exec'd, so signals reach it), its output in `log`.
class BackgroundProcess {
 public:
  BackgroundProcess(const std::string& command, const fs::path& log) : log_(log) {
    const std::string cmd = "exec " + command + " > '" + log.string() + "' 2>&1";
    pid_ = fork();
    if (pid_ == 0) {
      execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
  }
  ~BackgroundProcess() { stop(SIGKILL); }
  BackgroundProcess(const BackgroundProcess&) = delete;
  BackgroundProcess& operator=(const BackgroundProcess&) = delete;
  bool running() {
    if (pid_ <= 0) return false;
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    return pid_ > 0;
  }
  /// Waits up to timeout_s for the process to end by itself; its exit code (-1 when still running).
  int wait(double timeout_s) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int>(timeout_s * 1e3));
    while (running() && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    return running() ? -1 : code_;
  }
  /// Sends `sig` and waits for the end: the exit code (128 + signal when killed by one).
  int stop(int sig) {
    if (!running()) return code_;
    kill(pid_, sig);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return code_;
  }
  std::string log() const {
    std::ifstream in(log_);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

 private:
  fs::path log_;
  pid_t pid_ = -1;
  int code_ = -1;
};

}  // namespace hvs::test
