#pragma once
// bench_serve's helpers for the server it starts itself (--spawn) and for its command line: start
// `hvs serve` on a free port and wait for it, stop it, read its memory.
#include <sys/types.h>

#include <string>
#include <utility>
#include <vector>

namespace hvs::bench {

/// `s` split at `sep`, empty parts dropped.
std::vector<std::string> split(const std::string& s, char sep);

/// The words of a command line: split at blanks, with '...' and "..." quoting ('' is an empty word).
std::vector<std::string> shell_words(const std::string& s);

/// VmRSS and VmHWM of a process [kB]; 0 when unreadable.
std::pair<long, long> rss_kb(pid_t pid);

struct Spawned {
  pid_t pid = 0;
  std::string target, log, port_file;  ///< HOST:PORT once serving; the server's log; the port file it writes
};

/// Starts `spawn` ("hvs serve ARGS...", a leading "hvs" replaced by `hvs_bin`), adding --listen 127.0.0.1:0 and
/// --port-file when missing, stdout and stderr to a log file, and waits (up to 180 s) for the port file.
/// `backend` gets the value of --backend if given. False (with a message on stderr) when it cannot start.
bool spawn_server(const std::string& spawn, const std::string& hvs_bin, Spawned& s, std::string& backend);

/// SIGTERM, then the exit status (or -1 after 60 s, when it is killed); `stop_s` the seconds it took.
int stop_server(Spawned& s, double& stop_s);

}  // namespace hvs::bench
