// ServerOptions: every setting of fabloc-server with its default, and the parser that fills it from
// the command line and the environment (FABLOC_GRPC_ADDR, ...; a flag wins over its variable).
//
// Authentication default: with --api-keys FILE every request needs a key. Without it, the server
// runs without authentication only when both listeners are on loopback addresses (local
// development), and says so loudly in its log; on any other address it refuses to start unless
// --allow-unauthenticated says that is intended (e.g. behind an authenticating proxy).
#pragma once

#include <optional>
#include <string>
#include <utility>

#include "core/status.h"
#include "server/tls_config.h"

namespace fabloc::server {

struct ServerOptions {
  std::string grpc_addr = "127.0.0.1:50051";  // host:port; port 0 picks a free port
  std::string http_addr = "127.0.0.1:8080";
  // Versioned model files per site (model_store.h). Empty: models live in memory only and are lost
  // at exit.
  std::string model_dir;
  int threads = 0;         // localize threads; 0 = one per core
  int queue = 256;         // localize requests that may wait for a thread; more are refused (503)
  int train_threads = 1;   // trainings at once (each uses the cores its TrainOptions allow)
  int train_queue = 4;     // trainings that may wait for one of those; more are refused (503)
  int http_threads = 32;   // HTTP connections served at once
  int grpc_max_streams = 100;  // gRPC calls one connection may have open at once
  // Trained from default_site_csv at start when it has no stored model. Empty: no default site.
  std::string default_site = "ujiindoorloc";
  std::string default_site_csv;  // the bundled UJIIndoorLoc training set unless given
  // Detector of the default site's training; both 0 = tuned (slower start, better accuracy).
  double default_site_pzge = 0.0;
  double default_site_pzgne = 0.0;
  std::string api_keys;            // auth.h's JSON key file; reloaded on SIGHUP
  bool allow_unauthenticated = false;
  TlsOptions tls;                  // --tls-cert, --tls-key, --tls-client-ca; both ports
  std::string log_level = "info";  // trace, debug, info, warn, error, critical, off
  // Written atomically once both listeners are bound: {"grpc_port":N,"http_port":M}.
  std::string ready_file;
  int watch_interval_ms = 2000;    // re-scan of model_dir for other replicas' versions; 0 = never
  size_t max_body_bytes = 256u << 20;  // largest HTTP request body (a CSV upload)
  int drain_seconds = 30;          // how long shutdown waits for requests in flight
};

// Fills `options` from argv and the environment. Returns an exit code when the process should end
// now (after --help: 0; after a usage error, already printed: non-zero), nullopt to go on.
// `bundled_csv` is default_site_csv's default.
std::optional<int> ParseServerOptions(int argc, char** argv, const std::string& bundled_csv,
                                      ServerOptions* options);

// Splits "host:port" or "[v6]:port". Errors: INVALID_ARGUMENT naming `flag` and the value.
StatusOr<std::pair<std::string, int>> ParseHostPort(const std::string& address,
                                                    const std::string& flag);

// "127.0.0.1" (any 127.x), "::1", "localhost".
bool IsLoopbackHost(const std::string& host);

}  // namespace fabloc::server
