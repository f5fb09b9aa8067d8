// ServerProcess implementation: fork+execve with a prepared environment (no allocation after fork),
// output to a log file, ports from the ready file's JSON; the child dies with the test process.
#include "tests/testing/server_process.h"

#include <fcntl.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/testing/die_with_parent.h"

extern char** environ;

namespace fabloc::testing {
namespace {

std::string MakeTempDir(const std::string& prefix) {
  std::string pattern = "/tmp/" + prefix + "-XXXXXX";
  if (mkdtemp(pattern.data()) == nullptr) {
    ADD_FAILURE() << "mkdtemp(" << pattern << ") failed: " << std::strerror(errno);
    return {};
  }
  return pattern;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The child's environment: ours with `overrides` replacing or adding entries.
std::vector<std::string> ChildEnvironment(const std::vector<std::pair<std::string, std::string>>& overrides) {
  std::vector<std::string> env;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string entry = *e;
    bool overridden = false;
    for (const auto& [k, v] : overrides) overridden |= entry.rfind(k + "=", 0) == 0;
    if (!overridden) env.push_back(entry);
  }
  for (const auto& [k, v] : overrides) env.push_back(k + "=" + v);
  return env;
}

std::vector<char*> CPointers(std::vector<std::string>& strings) {
  std::vector<char*> out;
  for (auto& s : strings) out.push_back(s.data());
  out.push_back(nullptr);
  return out;
}

}  // namespace

ScopedTempDir::ScopedTempDir(const std::string& prefix) : path_(MakeTempDir(prefix)) {}

ScopedTempDir::~ScopedTempDir() {
  std::error_code ec;
  if (!path_.empty()) std::filesystem::remove_all(path_, ec);
}

bool WaitFor(const std::function<bool()>& condition, std::chrono::milliseconds timeout,
             std::chrono::milliseconds poll) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    if (condition()) return true;
    if (std::chrono::steady_clock::now() >= deadline) return condition();
    std::this_thread::sleep_for(poll);
  }
}

std::unique_ptr<ServerProcess> ServerProcess::Start(ServerProcessOptions options) {
  std::unique_ptr<ServerProcess> p(new ServerProcess());
  p->work_dir_ = MakeTempDir("fabloc-server-run");
  if (p->work_dir_.empty()) return nullptr;
  p->log_path_ = p->work_dir_ + "/server.log";
  p->ready_path_ = p->work_dir_ + "/ready.json";
  if (options.model_dir.empty()) {
    p->model_dir_ = MakeTempDir("fabloc-models");
    if (p->model_dir_.empty()) return nullptr;
    p->owns_model_dir_ = true;
  } else {
    p->model_dir_ = options.model_dir;
  }

  std::vector<std::string> argv = {FABLOC_SERVER_BIN,  "--grpc-addr",  "127.0.0.1:0",
                                   "--http-addr",      "127.0.0.1:0",  "--ready-file",
                                   p->ready_path_,     "--default-site", "",
                                   "--model-dir",      p->model_dir_};
  argv.insert(argv.end(), options.args.begin(), options.args.end());
  std::vector<std::string> env = ChildEnvironment(options.env);
  std::vector<char*> c_argv = CPointers(argv);
  std::vector<char*> c_env = CPointers(env);

  const int log_fd = open(p->log_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log_fd < 0) {
    ADD_FAILURE() << "cannot create server log " << p->log_path_ << ": " << std::strerror(errno);
    return nullptr;
  }
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    close(log_fd);
    ADD_FAILURE() << "fork failed: " << std::strerror(errno);
    return nullptr;
  }
  if (pid == 0) {
    // Child: only async-signal-safe calls until exec. It dies with the test process, so a test
    // that aborts leaves no server behind.
    if (!DieWithParent(parent)) _exit(127);
    dup2(log_fd, STDOUT_FILENO);
    dup2(log_fd, STDERR_FILENO);
    const int devnull = open("/dev/null", O_RDONLY);
    if (devnull >= 0) dup2(devnull, STDIN_FILENO);
    execve(c_argv[0], c_argv.data(), c_env.data());
    _exit(127);
  }
  close(log_fd);
  p->pid_ = pid;
  if (options.wait_ready && !p->WaitReady()) return nullptr;
  return p;
}

bool ServerProcess::WaitReady(std::chrono::milliseconds timeout) {
  bool exited = false;
  const bool ready = WaitFor(
      [&] {
        if (Exited()) {
          exited = true;
          return true;
        }
        return std::filesystem::exists(ready_path_);
      },
      timeout, std::chrono::milliseconds(20));
  if (!exited && ready) {
    const auto json = nlohmann::json::parse(ReadFile(ready_path_), nullptr, /*allow_exceptions=*/false);
    if (json.is_object() && json.contains("grpc_port") && json.contains("http_port")) {
      grpc_port_ = json["grpc_port"].get<int>();
      http_port_ = json["http_port"].get<int>();
      if (grpc_port_ > 0 && http_port_ > 0) return true;
    }
    ADD_FAILURE() << "bad ready file " << ready_path_ << ": '" << ReadFile(ready_path_) << "'\nserver log:\n"
                  << Log();
    return false;
  }
  if (exited) {
    ADD_FAILURE() << "fabloc-server exited with code " << exit_code_ << " before it was ready\nserver log:\n"
                  << Log();
  } else {
    ADD_FAILURE() << "fabloc-server not ready after " << timeout.count() << " ms\nserver log:\n" << Log();
  }
  return false;
}

std::string ServerProcess::grpc_target() const { return "127.0.0.1:" + std::to_string(grpc_port_); }
std::string ServerProcess::http_base() const { return "http://127.0.0.1:" + std::to_string(http_port_); }

void ServerProcess::Reap(int wait_status) {
  if (WIFEXITED(wait_status)) {
    exit_code_ = WEXITSTATUS(wait_status);
  } else if (WIFSIGNALED(wait_status)) {
    exit_code_ = 128 + WTERMSIG(wait_status);
  }
  pid_ = -1;
}

bool ServerProcess::Exited() {
  if (pid_ <= 0) return true;
  int status = 0;
  const pid_t r = waitpid(pid_, &status, WNOHANG);
  if (r == pid_) {
    Reap(status);
    return true;
  }
  return false;
}

int ServerProcess::Stop(int signal) {
  if (pid_ <= 0) return exit_code_;
  kill(pid_, signal);
  if (!WaitFor([&] { return Exited(); }, std::chrono::seconds(120), std::chrono::milliseconds(10))) {
    ADD_FAILURE() << "fabloc-server (pid " << pid_ << ") did not exit after signal " << signal
                  << "; killing it\nserver log:\n"
                  << Log();
    Kill();
  }
  return exit_code_;
}

void ServerProcess::Kill() {
  if (pid_ <= 0) return;
  kill(pid_, SIGKILL);
  int status = 0;
  if (waitpid(pid_, &status, 0) == pid_) Reap(status);
}

std::string ServerProcess::Log() const { return ReadFile(log_path_); }

ServerProcess::~ServerProcess() {
  if (pid_ > 0) Stop(SIGTERM);
  std::error_code ec;
  if (owns_model_dir_) std::filesystem::remove_all(model_dir_, ec);
  if (!work_dir_.empty()) std::filesystem::remove_all(work_dir_, ec);
}

}  // namespace fabloc::testing
