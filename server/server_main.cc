// fabloc-server's main: flags, logging, Server, and the signal loop. Signals are blocked in every
// thread and taken synchronously with sigwait here, so no work runs in a signal handler:
// SIGTERM/SIGINT drain and exit 0, SIGHUP reloads the API key file.
#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <thread>

#include "server/server.h"

int main(int argc, char** argv) {
  // Before any thread exists, so every thread inherits the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  fabloc::server::ServerOptions options;
  if (std::optional<int> exit_code =
          fabloc::server::ParseServerOptions(argc, argv, FABLOC_BUNDLED_DATA, &options)) {
    return *exit_code;
  }
  spdlog::set_level(spdlog::level::from_str(options.log_level));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");

  fabloc::server::Server server(options);
  if (fabloc::Status s = server.Start(); !s.ok()) {
    spdlog::critical("fabloc-server cannot start: {}", s.ToString());
    server.Shutdown();
    return 1;
  }

  for (;;) {
    int signal_number = 0;
    if (sigwait(&signals, &signal_number) != 0) continue;
    if (signal_number == SIGHUP) {
      server.ReloadApiKeys();
      continue;
    }
    spdlog::info("{}: draining requests in flight, then exiting", strsignal(signal_number));
    break;
  }

  // A training cannot be interrupted; past the drain time the process exits without it (its model
  // was not stored yet, so nothing on disk is half-written).
  std::mutex mu;
  std::condition_variable cv;
  bool drained = false;
  std::thread drain([&] {
    server.Shutdown();
    std::lock_guard<std::mutex> lock(mu);
    drained = true;
    cv.notify_all();
  });
  std::unique_lock<std::mutex> lock(mu);
  if (!cv.wait_for(lock, std::chrono::seconds(options.drain_seconds + 5), [&] { return drained; })) {
    spdlog::warn("shutdown: still busy after {} s (a training?); exiting without it",
                 options.drain_seconds + 5);
    spdlog::shutdown();
    _exit(0);
  }
  lock.unlock();
  drain.join();
  spdlog::info("fabloc-server stopped");
  return 0;
}
