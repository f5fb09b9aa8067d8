// ServerOptions: CLI11 flags, each with an environment variable.
#include "server/server_options.h"

#include <CLI/CLI.hpp>

#include <cstdlib>
#include <string>

#include "core/site_model.h"

namespace fabloc::server {

std::optional<int> ParseServerOptions(int argc, char** argv, const std::string& bundled_csv,
                                      ServerOptions* o) {
  o->default_site_csv = bundled_csv;
  CLI::App app("fabloc-server: WiFi indoor localization (FAB-MAP) over gRPC and HTTP/JSON");
  // Repeated flags: the last one wins (test harnesses append overrides).
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.set_version_flag("--version", std::string("fabloc-server ") + FABLOC_VERSION + " (model file format " +
                                        std::to_string(ModelFileFormat()) + ")");
  app.add_option("--grpc-addr", o->grpc_addr, "gRPC listen address host:port (port 0: any free)")
      ->envname("FABLOC_GRPC_ADDR")->capture_default_str();
  app.add_option("--http-addr", o->http_addr, "HTTP/JSON listen address host:port")
      ->envname("FABLOC_HTTP_ADDR")->capture_default_str();
  app.add_option("--model-dir", o->model_dir,
                 "directory of versioned model files per site (empty: keep models in memory only)")
      ->envname("FABLOC_MODEL_DIR");
  app.add_option("--threads", o->threads, "localize threads (0: one per core)")
      ->envname("FABLOC_THREADS")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--queue", o->queue, "localize requests that may wait; beyond it 503/RESOURCE_EXHAUSTED")
      ->envname("FABLOC_QUEUE")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--train-threads", o->train_threads, "trainings that may run at once")
      ->envname("FABLOC_TRAIN_THREADS")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--train-queue", o->train_queue,
                 "trainings that may wait for a training thread; beyond it 503/RESOURCE_EXHAUSTED")
      ->envname("FABLOC_TRAIN_QUEUE")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--http-threads", o->http_threads, "HTTP connections served at once")
      ->envname("FABLOC_HTTP_THREADS")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--grpc-max-streams", o->grpc_max_streams,
                 "gRPC calls one connection may have open at once; a client's further calls wait on its side")
      ->envname("FABLOC_GRPC_MAX_STREAMS")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--default-site", o->default_site,
                 "site trained from --default-site-csv at start when it has no stored model (\"\": none)")
      ->envname("FABLOC_DEFAULT_SITE")->capture_default_str();
  app.add_option("--default-site-csv", o->default_site_csv, "UJIIndoorLoc-layout CSV (or .csv.gz)")
      ->envname("FABLOC_DEFAULT_SITE_CSV")->capture_default_str();
  app.add_option("--default-site-pzge", o->default_site_pzge,
                 "fixed PzGe for the default site (with --default-site-pzgne; 0: tune)")
      ->envname("FABLOC_DEFAULT_SITE_PZGE");
  app.add_option("--default-site-pzgne", o->default_site_pzgne, "fixed PzGne for the default site")
      ->envname("FABLOC_DEFAULT_SITE_PZGNE");
  app.add_option("--api-keys", o->api_keys, "JSON API key file (reloaded on SIGHUP)")
      ->envname("FABLOC_API_KEYS");
  app.add_flag("--allow-unauthenticated", o->allow_unauthenticated,
               "serve without authentication even on non-loopback addresses")
      ->envname("FABLOC_ALLOW_UNAUTHENTICATED");
  app.add_option("--tls-cert", o->tls.cert_file, "PEM certificate chain (TLS on both ports)")
      ->envname("FABLOC_TLS_CERT");
  app.add_option("--tls-key", o->tls.key_file, "PEM private key")->envname("FABLOC_TLS_KEY");
  app.add_option("--tls-client-ca", o->tls.client_ca_file, "PEM CA bundle: require client certificates")
      ->envname("FABLOC_TLS_CLIENT_CA");
  app.add_option("--log-level", o->log_level, "trace, debug, info, warn, error, critical, off")
      ->envname("FABLOC_LOG_LEVEL")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}))
      ->capture_default_str();
  app.add_option("--ready-file", o->ready_file,
                 "write {\"grpc_port\":N,\"http_port\":M} here once both ports listen")
      ->envname("FABLOC_READY_FILE");
  app.add_option("--watch-interval-ms", o->watch_interval_ms,
                 "re-scan --model-dir for versions other replicas stored (0: never)")
      ->envname("FABLOC_WATCH_INTERVAL_MS")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--max-body-bytes", o->max_body_bytes, "largest HTTP request body")
      ->envname("FABLOC_MAX_BODY_BYTES")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--drain-seconds", o->drain_seconds, "shutdown waits this long for requests in flight")
      ->envname("FABLOC_DRAIN_SECONDS")->check(CLI::NonNegativeNumber)->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return std::nullopt;
}

StatusOr<std::pair<std::string, int>> ParseHostPort(const std::string& address,
                                                    const std::string& flag) {
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == address.size()) {
    return Status::InvalidArgument(flag + " '" + address + "': expected host:port");
  }
  std::string host = address.substr(0, colon);
  if (host.front() == '[') {
    if (host.back() != ']') return Status::InvalidArgument(flag + " '" + address + "': unclosed '['");
    host = host.substr(1, host.size() - 2);
  }
  const std::string port_text = address.substr(colon + 1);
  char* end = nullptr;
  const long port = std::strtol(port_text.c_str(), &end, 10);
  if (*end != '\0' || port < 0 || port > 65535) {
    return Status::InvalidArgument(flag + " '" + address + "': port '" + port_text +
                                   "' is not a number in 0..65535");
  }
  return std::make_pair(host, static_cast<int>(port));
}

bool IsLoopbackHost(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

}  // namespace fabloc::server
