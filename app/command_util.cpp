#include "app/command_util.hpp"

#include "core/loader_util.hpp"

namespace hvs::app {

Result<std::string> first_line_of(const std::string& path, const char* what) {
  auto bytes = detail::read_file_bytes(path);
  if (!bytes) return Error{std::string(what) + " " + bytes.message()};
  std::string s = bytes->substr(0, bytes->find('\n'));
  while (!s.empty() && (s.back() == '\r' || s.back() == ' ' || s.back() == '\t')) s.pop_back();
  if (s.empty()) return Error{std::string(what) + " " + path + ": the first line is empty"};
  return s;
}

sigset_t block_stop_signals() {
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGTERM);
  sigaddset(&sigs, SIGINT);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  signal(SIGPIPE, SIG_IGN);
  return sigs;
}

Status queue_credentials(const QueueCommandArgs& a, queue::JobQueueParams& p) {
  p.url = a.nats;
  p.creds_file = a.creds;
  p.tls_ca = a.tls_ca;
  p.user = a.user;
  if (!a.token_file.empty()) {
    auto t = first_line_of(a.token_file, "--token-file");
    if (!t) return t.error();
    p.token = *t;
  }
  if (!a.password_file.empty()) {
    if (a.user.empty()) return Error{"--password-file needs --user"};
    auto pw = first_line_of(a.password_file, "--password-file");
    if (!pw) return pw.error();
    p.password = *pw;
  }
  return {};
}

}  // namespace hvs::app
