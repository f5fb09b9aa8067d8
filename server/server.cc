// Server: construction order, listeners, ready file and the draining shutdown.
#include "server/server.h"

#include <absl/synchronization/mutex.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <thread>

#include "core/site_model.h"
#include "server/auth.h"
#include "server/dispatcher.h"
#include "server/grpc_service.h"
#include "server/http_facade.h"
#include "server/localizer_service.h"
#include "server/metrics.h"
#include "server/model_dir_watcher.h"
#include "server/model_store.h"
#include "server/site_registry.h"
#include "server/tls_config.h"
#include "server/training_lease.h"

namespace fabloc::server {
namespace {

constexpr int kMaxGrpcMessageBytes = 64 << 20;  // one Train batch; Localize requests are far smaller

}  // namespace

Server::Server(Options options) : options_(std::move(options)) {}

Server::~Server() { Shutdown(); }

Status Server::StartAuth() {
  if (!options_.api_keys.empty()) {
    if (options_.allow_unauthenticated) {
      return Status::InvalidArgument("--api-keys and --allow-unauthenticated contradict each other; give one");
    }
    StatusOr<std::unique_ptr<Authenticator>> auth = Authenticator::FromFile(options_.api_keys);
    if (!auth.ok()) return auth.status();
    auth_ = std::move(*auth);
    spdlog::info("authentication on: {} API keys from {} (SIGHUP reloads)", auth_->key_count(),
                 options_.api_keys);
    return Status::Ok();
  }
  if (!options_.allow_unauthenticated) {
    for (const auto& [flag, address] : {std::pair<const char*, const std::string&>{"--grpc-addr", options_.grpc_addr},
                                        {"--http-addr", options_.http_addr}}) {
      StatusOr<std::pair<std::string, int>> hp = ParseHostPort(address, flag);
      if (!hp.ok()) return hp.status();
      if (!IsLoopbackHost(hp->first)) {
        return Status::FailedPrecondition(
            std::string(flag) + " " + address +
            " is not a loopback address and no --api-keys file was given: refusing to serve "
            "without authentication (give --api-keys FILE, or --allow-unauthenticated if "
            "something in front of the server authenticates)");
      }
    }
  }
  auth_ = Authenticator::Disabled();
  spdlog::warn("*** AUTHENTICATION IS OFF: every caller may localize, train and delete sites. "
               "Give --api-keys FILE to require API keys. ***");
  return Status::Ok();
}

Status Server::StartGrpc() {
  // Debian's Abseil is built with its mutexes' deadlock detection on: every lock gRPC takes for a
  // call then updates a global lock graph (a few percent of a Localize call's CPU in `perf`). It is
  // a debugging aid; a release server runs without it, as an NDEBUG build of Abseil would.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  std::shared_ptr<grpc::ServerCredentials> credentials =
      tls_ ? tls_->GrpcCredentials() : grpc::InsecureServerCredentials();
  builder.AddListeningPort(options_.grpc_addr, credentials, &grpc_port_);
  builder.SetMaxReceiveMessageSize(kMaxGrpcMessageBytes);
  // Without this gRPC binds with SO_REUSEPORT, and a second server on a port in use would start
  // and share its traffic instead of failing.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  // Idle or vanished clients must not hold connections for ever: close a connection idle for five
  // minutes, and probe quiet ones so a peer that disappeared is noticed.
  builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_IDLE_MS, 5 * 60 * 1000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, 60 * 1000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 20 * 1000);
  // gRPC reads every call a client opens and keeps it until a thread takes it, however many: a
  // client that sends faster than the server answers grew it by hundreds of MB, and no call
  // reached the localize queue's limit to be refused (docs/configuration.md). HTTP/2's stream
  // limit keeps the excess on the client's side, where its deadline runs.
  builder.AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, options_.grpc_max_streams);
  builder.RegisterService(grpc_service_.get());
  grpc_server_ = builder.BuildAndStart();
  if (grpc_server_ == nullptr || grpc_port_ == 0) {
    grpc_server_.reset();
    return Status::Unavailable("--grpc-addr " + options_.grpc_addr +
                               ": cannot listen (address in use or not local?)");
  }
  return Status::Ok();
}

Status Server::BindHttp() {
  StatusOr<std::pair<std::string, int>> hp = ParseHostPort(options_.http_addr, "--http-addr");
  if (!hp.ok()) return hp.status();
  HttpFacade::Options http_options;
  http_options.threads = options_.http_threads;
  http_options.max_body_bytes = options_.max_body_bytes;
  http_options.tls = tls_.get();
  StatusOr<std::unique_ptr<HttpFacade>> http =
      HttpFacade::Create(service_.get(), [this] { return RenderMetrics(); }, http_options);
  if (!http.ok()) return http.status();
  http_ = std::move(*http);
  StatusOr<int> port = http_->Bind(hp->first, hp->second);
  if (!port.ok()) return port.status();
  http_port_ = *port;
  return Status::Ok();
}

Status Server::WriteReadyFile() const {
  if (options_.ready_file.empty()) return Status::Ok();
  const nlohmann::json ready = {{"grpc_port", grpc_port_}, {"http_port", http_port_}};
  Status s = WriteFileAtomically(options_.ready_file, ready.dump());
  return s.ok() ? s : s.WithContext("--ready-file");
}

std::string Server::RenderMetrics() const {
  std::vector<PoolGauges> pools;
  for (const auto& [name, pool] :
       {std::pair<const char*, const Dispatcher*>{"localize", localize_pool_.get()},
        {"train", train_pool_.get()}}) {
    PoolGauges g;
    g.pool = name;
    g.queue_depth = pool->queue_depth();
    g.queue_capacity = pool->queue_capacity();
    g.busy_threads = pool->busy_threads();
    g.threads = pool->threads();
    g.rejected = pool->rejected();
    pools.push_back(std::move(g));
  }
  return metrics_->Render(pools, registry_->List());
}

Status Server::Start() {
  FABLOC_RETURN_IF_ERROR(StartAuth());
  if (options_.tls.enabled()) {
    StatusOr<TlsConfig> tls = TlsConfig::Load(options_.tls);
    if (!tls.ok()) return tls.status();
    tls_ = std::make_unique<TlsConfig>(std::move(*tls));
    spdlog::info("TLS on both ports: {}", tls_->description());
  }
  registry_ = std::make_unique<SiteRegistry>();
  registry_->SetChangeListener([this] { UpdateHealth(); });
  if (!options_.model_dir.empty()) {
    StatusOr<std::unique_ptr<ModelStore>> store = ModelStore::Open(options_.model_dir);
    if (!store.ok()) return store.status();
    store_ = std::move(*store);
    for (const std::string& path : store_->RemoveLeftovers()) {
      spdlog::warn("model directory: removed {}, left behind by an interrupted save or delete", path);
    }
  } else {
    spdlog::warn("no --model-dir: trained models live in memory only and are lost at exit");
  }
  metrics_ = std::make_unique<Metrics>();
  const int threads = options_.threads > 0
                          ? options_.threads
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  localize_pool_ = std::make_unique<Dispatcher>(
      Dispatcher::Options{"localize", threads, static_cast<size_t>(options_.queue)});
  // TrainingLeases admits --train-threads running and --train-queue waiting trainings; each
  // admitted one gets a pool thread of its own (the waiting ones wait there), and the pool's queue
  // only absorbs the moment a thread takes to finish its task after it answered.
  trainings_ = std::make_unique<TrainingLeases>(registry_.get(), store_.get(),
                                                options_.train_threads, options_.train_queue);
  const int train_places = options_.train_threads + options_.train_queue;
  train_pool_ = std::make_unique<Dispatcher>(
      Dispatcher::Options{"train", train_places, static_cast<size_t>(train_places)});

  ServiceCore core;
  core.registry = registry_.get();
  core.store = store_.get();
  core.localize_pool = localize_pool_.get();
  core.train_pool = train_pool_.get();
  core.trainings = trainings_.get();
  core.auth = auth_.get();
  core.metrics = metrics_.get();
  core.train_threads = threads;
  service_ = std::make_unique<LocalizerService>(core);

  if (store_) {
    watcher_ = std::make_unique<ModelDirWatcher>(store_.get(), registry_.get());
    watcher_->LoadAll();
    spdlog::info("model directory {}: {} sites", store_->dir(), registry_->List().size());
  }

  // Both ports are bound before the default site's training is queued (a port in use must not
  // wait for a training to fail the start), and serve only after it is queued (so no probe sees
  // a server ready without its default site).
  grpc_service_ = std::make_unique<GrpcService>(service_.get());
  FABLOC_RETURN_IF_ERROR(StartGrpc());
  FABLOC_RETURN_IF_ERROR(BindHttp());
  if (!options_.default_site.empty()) {
    v1::TrainOptions train_options;
    train_options.set_pzge(options_.default_site_pzge);
    train_options.set_pzgne(options_.default_site_pzgne);
    FABLOC_RETURN_IF_ERROR(
        service_->TrainDefaultSite(options_.default_site, options_.default_site_csv, train_options));
  }
  http_->Start();
  {
    MutexLock lock(&health_mu_);
    health_started_ = true;
  }
  UpdateHealth();
  if (watcher_ && options_.watch_interval_ms > 0) {
    watcher_->Start(std::chrono::milliseconds(options_.watch_interval_ms));
  }
  FABLOC_RETURN_IF_ERROR(WriteReadyFile());
  spdlog::info("fabloc-server serving: gRPC on {} (port {}), HTTP on {} (port {}), {} localize threads, "
               "queue {}, {} training slots",
               options_.grpc_addr, grpc_port_, options_.http_addr, http_port_, threads,
               options_.queue, options_.train_threads);
  return Status::Ok();
}

void Server::UpdateHealth() {
  MutexLock lock(&health_mu_);
  if (!health_started_) return;
  // Computed under the lock: whichever change comes last sets the status last.
  const bool ready = service_->CheckReadiness().ready;
  grpc::HealthCheckServiceInterface* health = grpc_server_->GetHealthCheckService();
  health->SetServingStatus("", ready);
  health->SetServingStatus(v1::Localizer::service_full_name(), ready);
}

Status Server::ReloadApiKeys() {
  if (auth_ == nullptr || !auth_->enabled()) {
    spdlog::info("SIGHUP: authentication is off; no API key file to reload");
    return Status::Ok();
  }
  Status s = auth_->Reload();
  if (s.ok()) {
    spdlog::info("SIGHUP: reloaded {} API keys from {}", auth_->key_count(), auth_->path());
  } else {
    spdlog::error("SIGHUP: keeping the keys in force: {}", s.ToString());
  }
  return s;
}

void Server::Shutdown() {
  {
    MutexLock lock(&mu_);
    if (shutdown_started_) {
      while (!shutdown_done_) lock.Wait(&cv_);
      return;
    }
    shutdown_started_ = true;
  }
  {
    MutexLock lock(&health_mu_);
    health_started_ = false;
  }
  if (grpc_server_) grpc_server_->GetHealthCheckService()->Shutdown();
  if (watcher_) watcher_->Stop();
  // Both listeners drain at once; each waits for its requests in flight, which still need the pools.
  std::thread grpc_drain([this] {
    if (grpc_server_) {
      grpc_server_->Shutdown(std::chrono::system_clock::now() +
                             std::chrono::seconds(options_.drain_seconds));
    }
  });
  if (http_) http_->Stop();
  grpc_drain.join();
  if (localize_pool_) localize_pool_->Shutdown();
  if (train_pool_) train_pool_->Shutdown();
  if (grpc_server_) grpc_server_->Wait();
  {
    MutexLock lock(&mu_);
    shutdown_done_ = true;
  }
  cv_.notify_all();
}

void Server::Wait() {
  MutexLock lock(&mu_);
  while (!shutdown_done_) lock.Wait(&cv_);
}

}  // namespace fabloc::server
