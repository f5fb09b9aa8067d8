// ServerProcess: starts the real fabloc-server binary (FABLOC_SERVER_BIN) as a child process on
// loopback with ephemeral ports, learns the ports from its --ready-file, captures its output, and stops
// it. Every integration test talks to the server through this harness, so it is the one place that
// knows how the binary is launched.
#pragma once

#include <signal.h>
#include <sys/types.h>

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace fabloc::testing {

// A directory under /tmp removed (recursively) on destruction. Use it for a model dir that must
// outlive several ServerProcess instances.
class ScopedTempDir {
 public:
  explicit ScopedTempDir(const std::string& prefix = "fabloc-test");
  ~ScopedTempDir();
  ScopedTempDir(const ScopedTempDir&) = delete;
  ScopedTempDir& operator=(const ScopedTempDir&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

struct ServerProcessOptions {
  // Extra flags, appended after the harness's own (so they win where CLI11 takes the last value).
  std::vector<std::string> args = {};
  // Passed as --model-dir. Empty = a fresh temp dir, removed when this ServerProcess is destroyed.
  std::string model_dir = {};
  // Environment variables set (or overridden) for the child.
  std::vector<std::pair<std::string, std::string>> env = {};
  // Wait for the ready file (both listeners bound). Without it the ports are 0 until
  // WaitReady() succeeds.
  bool wait_ready = true;
};

// One running fabloc-server child. Not thread-safe; the accessors are safe to read from any thread
// once Start() returned.
class ServerProcess {
 public:
  // fork+exec FABLOC_SERVER_BIN with
  //   --grpc-addr 127.0.0.1:0 --http-addr 127.0.0.1:0 --ready-file <tmp> --default-site ""
  //   --model-dir <dir> <options.args...>
  // and, if wait_ready, waits (generously) for the ready file. On failure returns null after
  // ADD_FAILURE() with the server's log.
  static std::unique_ptr<ServerProcess> Start(ServerProcessOptions options);

  ~ServerProcess();  // Stop(SIGTERM) if still running; removes the temp dirs it created.
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  // Waits for the ready file; false (and ADD_FAILURE with the log) if the child exited or the
  // timeout passed.
  bool WaitReady(std::chrono::milliseconds timeout = std::chrono::seconds(180));

  int grpc_port() const { return grpc_port_; }
  int http_port() const { return http_port_; }
  std::string grpc_target() const;  // "127.0.0.1:<grpc_port>"
  std::string http_base() const;    // "http://127.0.0.1:<http_port>"
  pid_t pid() const { return pid_; }
  const std::string& model_dir() const { return model_dir_; }
  bool running() const { return pid_ > 0; }

  // Sends `signal`, waits for exit (SIGKILL after a long timeout, with ADD_FAILURE) and returns the
  // exit code, or 128+signal if a signal ended it. Returns the saved code if already stopped.
  int Stop(int signal = SIGTERM);
  // SIGKILL and reap.
  void Kill();
  // Non-blocking: true if the child has exited (and reaps it).
  bool Exited();

  // Captured stdout+stderr so far.
  std::string Log() const;

 private:
  ServerProcess() = default;
  void Reap(int wait_status);

  pid_t pid_ = -1;
  int exit_code_ = -1;
  int grpc_port_ = 0;
  int http_port_ = 0;
  std::string work_dir_;   // temp dir holding the log and ready file
  std::string model_dir_;
  bool owns_model_dir_ = false;
  std::string log_path_;
  std::string ready_path_;
};

// Polls `condition` every `poll` until it holds or `timeout` passes; returns its last value.
// Timeouts are generous on purpose: the machine is loaded and tests must not flake.
bool WaitFor(const std::function<bool()>& condition,
             std::chrono::milliseconds timeout = std::chrono::seconds(60),
             std::chrono::milliseconds poll = std::chrono::milliseconds(50));

}  // namespace fabloc::testing
