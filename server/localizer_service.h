// LocalizerService: the one implementation of every RPC, called by both the gRPC service and the
// HTTP facade, which only translate.
//
// Localize and Train are asynchronous: Localize queues its work on the localize dispatcher and
// Train on the training dispatcher, and each calls `done` exactly once (from a pool thread, or
// from the caller's thread when it is refused at once). ListSites, GetSite and DeleteSite answer
// on the calling thread. Every method authorizes through the Authenticator first:
//   Localize, LocalizeBatch: Scope::kLocalize on the site; ListSites, GetSite, ListPlaces:
//   Scope::kLocalize, no site;
//   Train, DeleteSite: Scope::kAdmin on the site. Train is authorized once, by AuthorizeTrain when
//   the call starts (before its upload is read); Train itself takes the TrainGrant it issued.
// Trainings wait their turn in a bounded queue (server/training_lease.h). Readiness (what /readyz
// and gRPC health report) is decided here too.
// Every answer is counted in Metrics and, with its request id, logged (successful Localize calls
// at debug level only, so the log keeps up with 10,000 requests per second).
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "fabloc/v1/localizer.pb.h"
#include "server/auth.h"
#include "server/dispatcher.h"
#include "server/metrics.h"
#include "server/model_store.h"
#include "server/site_registry.h"
#include "server/training_input.h"
#include "server/training_lease.h"

namespace fabloc::server {

// What a request carries besides its message. Cheap to copy.
struct RequestContext {
  std::string request_id;
  std::string authorization;  // the full "Authorization" header / "authorization" metadata value
  const char* protocol = "grpc";  // "grpc" or "http"; a metrics label
  Dispatcher::Clock::time_point start = Dispatcher::Clock::now();
  Dispatcher::Clock::time_point deadline = Dispatcher::Clock::time_point::max();
};

// A localize request already in the engine's terms: the HTTP facade reads the common JSON body
// straight into one (server/localize_scan_json.h), without a LocalizeRequest in between. Its
// readings are valid (present, in range, unique, 1 to kMaxReadingsPerScan) and its options are
// LocalizeOptionsOf's; the service still checks the site, the caller and the model.
struct LocalizeScan {
  std::string site;
  std::vector<Reading> readings;
  LocalizeOptions options;
  std::string track_token;
  int64_t timestamp_ms = 0;
};

// The state the RPCs work on. Owned by Server; every pointer outlives the service.
struct ServiceCore {
  SiteRegistry* registry = nullptr;
  const ModelStore* store = nullptr;  // null: models live in memory only
  Dispatcher* localize_pool = nullptr;
  // Runs admitted trainings: a thread per training place (slots + queue), so a waiting training
  // waits on a thread of its own and never holds up a running one.
  Dispatcher* train_pool = nullptr;
  TrainingLeases* trainings = nullptr;
  const Authenticator* auth = nullptr;  // never null; Authenticator::Disabled() when auth is off
  Metrics* metrics = nullptr;
  int train_threads = 1;  // TrainOptions::threads of each training
  // Tests only: called at the points where a lifecycle race would strike ("delete:begun" after a
  // delete's check and before its files go; "train:trained" after a training and before its
  // commit), so a test can force the interleaving there. Empty in the server.
  std::function<void(std::string_view stage, const std::string& site)> stage_hook;
};

// Proof that a caller may train one site. Only LocalizerService::AuthorizeTrain issues it.
class TrainGrant {
 public:
  const std::string& site() const { return site_; }

 private:
  friend class LocalizerService;
  explicit TrainGrant(std::string site) : site_(std::move(site)) {}
  std::string site_;
};

// What an edge hears while its training waits, and how it says its client left. Members may be
// empty.
struct TrainObserver {
  // Admitted, with `ahead` trainings before it (0: it starts at once). Runs on the caller's
  // thread before Train returns.
  std::function<void(int ahead)> queued;
  // It got its slot after waiting `waited`. Runs on a training thread.
  std::function<void(std::chrono::milliseconds waited)> started;
  // Polled while it waits; true ends the wait with CANCELLED.
  std::function<bool()> cancelled;
};

// Whether the server is ready to serve, and every site's state behind that answer.
struct Readiness {
  bool ready = true;
  std::vector<SiteSnapshot> sites;
};

inline constexpr size_t kMaxBatchScans = 1000;

// Thread-safe.
class LocalizerService {
 public:
  using Done = std::function<void(const Status&)>;

  explicit LocalizerService(ServiceCore core) : core_(core) {}

  // Runs the request on the calling thread when the localize pool has an idle thread and no
  // queue (`done` is then called before Localize returns), else queues it on the pool. `request`
  // and `response` must stay valid until `done` runs. Errors: RESOURCE_EXHAUSTED (queue full), DEADLINE_EXCEEDED (expired while queued),
  // NOT_FOUND (unknown site), UNAVAILABLE (site has no model yet), INVALID_ARGUMENT (bad field).
  void Localize(const RequestContext& ctx, const v1::LocalizeRequest* request,
                v1::LocalizeResponse* response, Done done);

  // The same for a request already decoded into the engine's terms; the answer and its errors
  // are those of the LocalizeRequest it was read from.
  void Localize(const RequestContext& ctx, const LocalizeScan* scan, v1::LocalizeResponse* response,
                Done done);

  // Localize's work on the calling thread (what a pool thread runs). A request with a track_token
  // or a timestamp_ms, or any request with `track`, is answered in its track (track_session.h)
  // and gets a track_token; INVALID_ARGUMENT names track_token when the token is refused.
  static Status RunLocalize(const ServiceCore& core, const RequestContext& ctx,
                            const v1::LocalizeRequest& request, v1::LocalizeResponse* response,
                            bool track = false);
  static Status RunLocalize(const ServiceCore& core, const RequestContext& ctx,
                            const LocalizeScan& scan, v1::LocalizeResponse* response);

  // Many scans at once on the localize pool, answered in order (see LocalizeBatchRequest): a
  // tracked batch runs as one track on one thread, an untracked one is shared over the pool. A
  // scan that fails on its own content (INVALID_ARGUMENT, NO_KNOWN_ACCESS_POINT) gets an empty
  // answer and a ScanError naming scans[i]; the others are answered, and a track goes on from the
  // last answered scan. `request` and `response` must stay valid until `done`. Errors of the call:
  // as Localize's for the site, the caller and the queue; INVALID_ARGUMENT for more than
  // kMaxBatchScans, a scan of another site, or a refused first track_token.
  void LocalizeBatch(const RequestContext& ctx, const v1::LocalizeBatchRequest* request,
                     v1::LocalizeBatchResponse* response, Done done);

  // Trains a new model of the granted site once a training slot is free (waiting in the queue
  // meanwhile, until ctx.deadline or `observer.cancelled`), stores it (with --model-dir), swaps it
  // in, and then calls `done`; requests in flight finish on the old model. `response` must stay
  // valid until `done`. Errors: INVALID_ARGUMENT, ABORTED (the site is already training),
  // FAILED_PRECONDITION (it is being deleted), RESOURCE_EXHAUSTED (every slot and queue place is
  // taken), DEADLINE_EXCEEDED / CANCELLED (while it waited), and the core's training errors.
  void Train(const RequestContext& ctx, const TrainGrant& grant, TrainingInput input,
             v1::TrainResponse* response, Done done, TrainObserver observer = {});

  // The one authorization of a Train call, made as soon as its site is known (HTTP: the path;
  // gRPC: the stream's header), before the upload is read.
  StatusOr<TrainGrant> AuthorizeTrain(const RequestContext& ctx, std::string_view site) const;

  Status ListSites(const RequestContext& ctx, const v1::ListSitesRequest& request,
                   v1::ListSitesResponse* response);
  // Errors: NOT_FOUND for an unknown site.
  Status GetSite(const RequestContext& ctx, const v1::GetSiteRequest& request, v1::Site* response);
  // A page of the serving model's places. Errors: INVALID_ARGUMENT (page_size, page_token; a token
  // of another model version), NOT_FOUND (unknown site), UNAVAILABLE (no model yet).
  Status ListPlaces(const RequestContext& ctx, const v1::ListPlacesRequest& request,
                    v1::ListPlacesResponse* response);
  // Unloads the site and removes its stored models. Errors: NOT_FOUND for an unknown site,
  // FAILED_PRECONDITION while it trains.
  Status DeleteSite(const RequestContext& ctx, const v1::DeleteSiteRequest& request,
                    v1::DeleteSiteResponse* response);

  // Trains `site` from the UJIIndoorLoc CSV at `csv_path` on the training pool unless it already
  // has a model (--default-site). The site shows as TRAINING meanwhile, FAILED if it fails.
  Status TrainDefaultSite(const std::string& site, const std::string& csv_path,
                          const v1::TrainOptions& options);

  // Ready when every site serves, or trains for the first time through the API; a site that
  // failed, or the default site in its first training, holds readiness back.
  Readiness CheckReadiness() const;

  // Counts and logs a request an edge refused before it reached a method here (a body that is not
  // JSON, a malformed Train stream), so metrics and the log see every answer.
  void RecordRefused(const RequestContext& ctx, const char* method, const Status& status) const {
    Finish(ctx, method, "", status);
  }

  const ServiceCore& core() const { return core_; }

 private:
  // Runs `run(ctx, response)` (which answers into `response` and returns its status) on the
  // localize pool, or on this thread when the pool is idle, then Finish and `done`.
  template <typename Run>
  void Dispatch(const RequestContext& ctx, v1::LocalizeResponse* response, Run run, Done done);
  Status CheckBatch(const RequestContext& ctx, const v1::LocalizeBatchRequest& request);
  Status RunTraining(const RequestContext& ctx, TrainingLease* lease,
                     std::vector<LabelledScan> scans, TrainOptions options,
                     v1::TrainResponse* response);
  void Finish(const RequestContext& ctx, const char* method, std::string_view site_label,
              const Status& status) const;
  void Stage(std::string_view stage, const std::string& site) const {
    if (core_.stage_hook) core_.stage_hook(stage, site);
  }

  const ServiceCore core_;
};

// A fresh request id ("5f3a9c1e-000042"), unique within the process and unlikely across replicas.
std::string NewRequestId();

// `candidate` if it is a usable client-supplied request id (1-64 of [A-Za-z0-9._-]), else a new one.
std::string RequestIdOrNew(std::string_view candidate);

}  // namespace fabloc::server
