// Server: the whole fabloc-server, wired together. It owns the site registry, the model store and
// its watcher, the two dispatchers (localize, train), metrics, the authenticator, the gRPC server
// (fabloc.v1.Localizer, grpc.health.v1.Health, server reflection) and the HTTP facade.
//
// Start() loads the newest good version of every stored site (a corrupt file is logged and skipped;
// an older good version serves), queues the default site's training when it has no stored model,
// binds both listeners and writes the ready file. Shutdown() drains: health turns NOT_SERVING, both
// listeners stop taking requests, requests in flight finish (gRPC ones for up to drain_seconds),
// then the pools finish what they accepted.
#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "core/status.h"
#include "server/server_options.h"
#include "server/thread_annotations.h"

namespace grpc {
class Server;
}

namespace fabloc::server {

class Authenticator;
class Dispatcher;
class GrpcService;
class HttpFacade;
class LocalizerService;
class Metrics;
class ModelDirWatcher;
class ModelStore;
class SiteRegistry;
class TlsConfig;
class TrainingLeases;

// Start, Shutdown and ReloadApiKeys may be called from different threads; each at most once except
// ReloadApiKeys.
class Server {
 public:
  using Options = ServerOptions;

  explicit Server(Options options);
  ~Server();  // Shutdown()

  // Errors (nothing keeps running then): a bad flag value, an unreadable key file or TLS material,
  // a model directory that cannot be opened, an address that cannot be bound, authentication off
  // on a non-loopback address without --allow-unauthenticated.
  Status Start();

  // Blocks until Shutdown() has finished.
  void Wait();

  // Drains and stops everything. Idempotent; safe to call when Start failed.
  void Shutdown();

  // Re-reads --api-keys (SIGHUP). OK and a no-op when authentication is off.
  Status ReloadApiKeys();

  int grpc_port() const { return grpc_port_; }
  int http_port() const { return http_port_; }

 private:
  Status StartAuth();
  Status StartGrpc();
  Status BindHttp();
  Status WriteReadyFile() const;
  // Sets gRPC health to the service's readiness; runs on every change of a site.
  void UpdateHealth();
  std::string RenderMetrics() const;

  const Options options_;

  // Members in dependency order: each may use the ones above it.
  std::unique_ptr<TlsConfig> tls_;
  std::unique_ptr<Authenticator> auth_;
  std::unique_ptr<SiteRegistry> registry_;
  std::unique_ptr<ModelStore> store_;
  std::unique_ptr<Metrics> metrics_;
  std::unique_ptr<Dispatcher> localize_pool_;
  std::unique_ptr<Dispatcher> train_pool_;
  std::unique_ptr<TrainingLeases> trainings_;
  std::unique_ptr<LocalizerService> service_;
  std::unique_ptr<ModelDirWatcher> watcher_;
  std::unique_ptr<GrpcService> grpc_service_;
  std::unique_ptr<grpc::Server> grpc_server_;
  std::unique_ptr<HttpFacade> http_;
  int grpc_port_ = 0;
  int http_port_ = 0;

  Mutex health_mu_;  // orders UpdateHealth calls, so the last change always wins
  bool health_started_ FABLOC_GUARDED_BY(health_mu_) = false;  // set once the gRPC server runs

  Mutex mu_;
  std::condition_variable_any cv_;
  bool shutdown_started_ FABLOC_GUARDED_BY(mu_) = false;
  bool shutdown_done_ FABLOC_GUARDED_BY(mu_) = false;
};

}  // namespace fabloc::server
