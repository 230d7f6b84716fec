#pragma once
// A running `hvs serve` (HVS_CLI) for the service tests: started on a free port (--port-file), its stderr in a
// log file, stopped with a signal, its exit code collected.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

namespace hvs::test {

class ServerProcess {
 public:
  /// `args` after `hvs serve` (must not contain --listen/--port-file). Waits up to `timeout_s` for the port.
  static std::unique_ptr<ServerProcess> start(const std::string& args, const std::filesystem::path& dir,
                                              const std::string& name, double timeout_s = 60) {
    auto s = std::unique_ptr<ServerProcess>(new ServerProcess);
    std::filesystem::create_directories(dir);
    s->port_file_ = dir / (name + ".port");
    s->log_file_ = dir / (name + ".log");
    std::filesystem::remove(s->port_file_);
    const std::string cmd = std::string("exec ") + HVS_CLI + " serve --listen 127.0.0.1:0 --port-file '" +
                            s->port_file_.string() + "' " + args + " > '" + s->log_file_.string() + "' 2>&1";
    s->pid_ = fork();
    if (s->pid_ == 0) {
      execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int>(timeout_s * 1000));
    while (std::chrono::steady_clock::now() < until) {
      std::ifstream in(s->port_file_);
      if (in >> s->port_ && s->port_ > 0) return s;
      int status = 0;
      if (waitpid(s->pid_, &status, WNOHANG) == s->pid_) {  // died before serving
        s->pid_ = -1;
        s->exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        return s;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return s;
  }

  ~ServerProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }

  bool serving() const { return pid_ > 0 && port_ > 0; }
  int port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  pid_t pid() const { return pid_; }

  /// Sends `sig` and waits up to `timeout_s`; the exit code (128 + signal when killed by one; -1 on timeout).
  int stop(int sig = SIGTERM, double timeout_s = 60) {
    if (pid_ <= 0) return exit_code_;
    kill(pid_, sig);
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int>(timeout_s * 1000));
    while (std::chrono::steady_clock::now() < until) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        return exit_code_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -1;
  }

  std::string log() const {
    std::ifstream in(log_file_);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

 private:
  ServerProcess() = default;
  pid_t pid_ = -1;
  int port_ = 0;
  int exit_code_ = -1;
  std::filesystem::path port_file_, log_file_;
};

}  // namespace hvs::test
