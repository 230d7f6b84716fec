#pragma once
// What the long-running commands share (`hvs serve`, `hvs worker`, `hvs site`): secrets read from files,
// SIGTERM / SIGINT taken by the main thread, and the NATS connection settings of the queue commands.
#include <signal.h>

#include <string>

#include "app/commands.hpp"
#include "core/result.hpp"
#include "server/job_queue.hpp"

namespace hvs::app {

/// The first line of a file (a token or password), trailing blanks removed; `what` ("--token-file") names the
/// flag in errors. An empty first line is an error.
Result<std::string> first_line_of(const std::string& path, const char* what);

/// Blocks SIGTERM and SIGINT in this thread and every thread started after it (they are taken with
/// sigtimedwait on the returned set) and ignores SIGPIPE. Call before any thread starts.
sigset_t block_stop_signals();

/// The server, credentials and TLS of --nats, --creds, --token-file, --user / --password-file, --tls-ca.
Status queue_credentials(const QueueCommandArgs& a, queue::JobQueueParams& p);

}  // namespace hvs::app
