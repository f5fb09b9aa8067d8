// NginxBalancer: Debian's nginx as a child process, running the shipped deploy/nginx/fabloc.conf
// in front of fabloc-server replicas on loopback, so tests exercise the balancer configuration an
// operator deploys. The file's upstream servers and listen ports are rewritten to the replicas'
// ephemeral ports; a generated main config keeps the pid file, logs and temp files in a temp dir
// (`-p`), `daemon off;`, so no root and no system paths are needed. StartBalancedReplicas starts
// replicas and the balancer together.
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <fstream>
#include <memory>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/testing/die_with_parent.h"
#include "tests/testing/loopback_ports.h"
#include "tests/testing/server_process.h"

namespace fabloc::testing {

// Not thread-safe.
class NginxBalancer {
 public:
  // `http_backends` / `grpc_backends` are "127.0.0.1:port" of each replica. Returns null after
  // ADD_FAILURE (with nginx's error log) when nginx is missing or does not start.
  static std::unique_ptr<NginxBalancer> Start(const std::vector<std::string>& http_backends,
                                              const std::vector<std::string>& grpc_backends) {
    std::unique_ptr<NginxBalancer> b(new NginxBalancer());
    if (b->dir_.path().empty()) return nullptr;
    std::string site = Rewrite(ReadFile(std::string(FABLOC_SOURCE_DIR) +
                                        "/deploy/nginx/fabloc.conf"),
                               http_backends, grpc_backends);
    if (site.empty()) return nullptr;
    // The ports were free when picked; if nginx loses the race for one, pick again.
    for (int attempt = 0; attempt < 5; ++attempt) {
      b->http_port_ = PickFreePort();
      b->grpc_port_ = PickFreePort();
      if (b->Launch(site) && b->WaitListening()) return b;
      b->Stop();
    }
    ADD_FAILURE() << "nginx did not start; error log:\n" << b->ErrorLog();
    return nullptr;
  }

  ~NginxBalancer() { Stop(); }

  int http_port() const { return http_port_; }
  int grpc_port() const { return grpc_port_; }
  std::string http_address() const { return "127.0.0.1:" + std::to_string(http_port_); }
  std::string grpc_address() const { return "127.0.0.1:" + std::to_string(grpc_port_); }
  std::string ErrorLog() const { return ReadFile(dir_.path() + "/error.log"); }

  // Fast shutdown (SIGTERM) and reap. Idempotent.
  void Stop() {
    if (pid_ <= 0) return;
    kill(pid_, SIGTERM);
    int status = 0;
    while (waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
    }
    pid_ = -1;
  }

 private:
  NginxBalancer() = default;

  static std::string ReadFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

  // The shipped file with its upstream `server` lines replaced by the replicas, and its listen
  // ports by placeholders filled in at launch.
  static std::string Rewrite(const std::string& conf, const std::vector<std::string>& http,
                             const std::vector<std::string>& grpc) {
    std::string out = std::regex_replace(conf, std::regex(R"(\n\s*server\s+[^\s;]+:\d+[^;\n]*;)"),
                                         "");
    auto servers = [](const std::vector<std::string>& backends) {
      std::string lines;
      for (const std::string& b : backends) lines += "\n    server " + b + " max_fails=2 fail_timeout=5s;";
      return lines;
    };
    const size_t http_block = out.find("upstream fabloc_http {");
    const size_t grpc_block = out.find("upstream fabloc_grpc {");
    if (http_block == std::string::npos || grpc_block == std::string::npos ||
        out.find("listen 8080;") == std::string::npos ||
        out.find("listen 50051 http2;") == std::string::npos) {
      ADD_FAILURE() << "deploy/nginx/fabloc.conf lacks the upstream blocks or listen lines "
                       "this test rewrites";
      return "";
    }
    // Later position first, so the earlier one stays valid.
    const bool http_first = http_block < grpc_block;
    const size_t first = http_first ? http_block : grpc_block;
    const size_t second = http_first ? grpc_block : http_block;
    out.insert(second + std::string("upstream fabloc_grpc {").size(),
               servers(http_first ? grpc : http));
    out.insert(first + std::string("upstream fabloc_http {").size(),
               servers(http_first ? http : grpc));
    out = std::regex_replace(out, std::regex(R"(listen 8080;)"), "listen 127.0.0.1:@HTTP_PORT@;");
    out = std::regex_replace(out, std::regex(R"(listen 50051 http2;)"),
                             "listen 127.0.0.1:@GRPC_PORT@ http2;");
    return out;
  }

  bool Launch(std::string site) {
    const std::string& d = dir_.path();
    site = std::regex_replace(site, std::regex("@HTTP_PORT@"), std::to_string(http_port_));
    site = std::regex_replace(site, std::regex("@GRPC_PORT@"), std::to_string(grpc_port_));
    std::ofstream(d + "/fabloc.conf") << site;
    std::ostringstream main;
    main << "daemon off;\nworker_processes 1;\npid " << d << "/nginx.pid;\n"
         << "error_log " << d << "/error.log info;\n";
    // As root, nginx would switch its worker to `nobody`, which cannot use the temp dir.
    if (geteuid() == 0) main << "user root;\n";
    main << "events { worker_connections 512; }\nhttp {\n  access_log off;\n";
    for (const char* temp : {"client_body", "proxy", "fastcgi", "uwsgi", "scgi"}) {
      main << "  " << temp << "_temp_path " << d << "/" << temp << ";\n";
    }
    main << "  include " << d << "/fabloc.conf;\n}\n";
    std::ofstream(d + "/nginx.conf") << main.str();

    std::vector<std::string> args = {"nginx", "-p", d, "-c", d + "/nginx.conf", "-e",
                                     d + "/error.log"};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const pid_t parent = getpid();
    pid_ = fork();
    if (pid_ < 0) return false;
    if (pid_ == 0) {
      if (!DieWithParent(parent)) _exit(127);
      execvp("nginx", argv.data());
      execv("/usr/sbin/nginx", argv.data());
      _exit(127);
    }
    return true;
  }

  bool WaitListening() {
    return WaitFor(
        [this] {
          int status = 0;
          if (pid_ > 0 && waitpid(pid_, &status, WNOHANG) == pid_) pid_ = -1;
          return pid_ < 0 || (PortAccepts(http_port_) && PortAccepts(grpc_port_));
        },
        std::chrono::seconds(30)) &&
           pid_ > 0;
  }

  ScopedTempDir dir_{"fabloc-nginx"};
  pid_t pid_ = -1;
  int http_port_ = 0;
  int grpc_port_ = 0;
};

// fabloc-server replicas sharing one model directory behind one nginx: the scale-out deploy/ runs.
// Members end in reverse order: nginx first, then the replicas.
struct BalancedReplicas {
  std::vector<std::unique_ptr<ServerProcess>> replicas;
  std::unique_ptr<NginxBalancer> nginx;
};

// Starts `count` replicas on `model_dir`, each watching it every 200 ms with 2 worker threads (so
// one replica picks up a model another trained), and nginx in front of all of them. Null after
// ADD_FAILURE when a replica or nginx does not start.
inline std::unique_ptr<BalancedReplicas> StartBalancedReplicas(const std::string& model_dir,
                                                               int count = 2) {
  auto balanced = std::make_unique<BalancedReplicas>();
  std::vector<std::string> http_backends, grpc_backends;
  for (int i = 0; i < count; ++i) {
    ServerProcessOptions options;
    options.model_dir = model_dir;
    options.args = {"--watch-interval-ms", "200", "--threads", "2"};
    std::unique_ptr<ServerProcess> replica = ServerProcess::Start(options);
    if (replica == nullptr) return nullptr;  // Start reported why
    http_backends.push_back("127.0.0.1:" + std::to_string(replica->http_port()));
    grpc_backends.push_back(replica->grpc_target());
    balanced->replicas.push_back(std::move(replica));
  }
  balanced->nginx = NginxBalancer::Start(http_backends, grpc_backends);
  if (balanced->nginx == nullptr) return nullptr;
  return balanced;
}

}  // namespace fabloc::testing
