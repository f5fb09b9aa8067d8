// LocalizerService: the one implementation of every RPC, called by both the gRPC service and the
// HTTP facade, which only translate.
//
// Localize and Train are asynchronous: Localize queues its work on the localize dispatcher and
// Train on the training dispatcher, and each calls `done` exactly once (from a pool thread, or
// from the caller's thread when it is refused at once). ListSites, GetSite and DeleteSite answer
// on the calling thread. Every method authorizes through the Authenticator first:
//   Localize, LocalizeBatch: Scope::kLocalize on the site; ListSites, GetSite, ListPlaces:
//   Scope::kLocalize, no site;
//   Train, DeleteSite: Scope::kAdmin on the site.
// Every answer is counted in Metrics and, with its request id, logged (successful Localize calls
// at debug level only, so the log keeps up with 10,000 requests per second).
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <string>
#include <string_view>

#include "core/status.h"
#include "fabloc/v1/localizer.pb.h"
#include "server/auth.h"
#include "server/dispatcher.h"
#include "server/metrics.h"
#include "server/model_store.h"
#include "server/site_registry.h"
#include "server/training_input.h"

namespace fabloc::server {

// What a request carries besides its message. Cheap to copy.
struct RequestContext {
  std::string request_id;
  std::string authorization;  // the full "Authorization" header / "authorization" metadata value
  const char* protocol = "grpc";  // "grpc" or "http"; a metrics label
  Dispatcher::Clock::time_point start = Dispatcher::Clock::now();
  Dispatcher::Clock::time_point deadline = Dispatcher::Clock::time_point::max();
};

// The state the RPCs work on. Owned by Server; every pointer outlives the service.
struct ServiceCore {
  SiteRegistry* registry = nullptr;
  const ModelStore* store = nullptr;  // null: models live in memory only
  Dispatcher* localize_pool = nullptr;
  Dispatcher* train_pool = nullptr;
  const Authenticator* auth = nullptr;  // never null; Authenticator::Disabled() when auth is off
  Metrics* metrics = nullptr;
  int train_threads = 1;  // TrainOptions::threads of each training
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

  // Localize's work on the calling thread (what a pool thread runs). A request with a track_token
  // or a timestamp_ms, or any request with `track`, is answered in its track (track_session.h)
  // and gets a track_token; INVALID_ARGUMENT names track_token when the token is refused.
  static Status RunLocalize(const ServiceCore& core, const RequestContext& ctx,
                            const v1::LocalizeRequest& request, v1::LocalizeResponse* response,
                            bool track = false);

  // Many scans at once on the localize pool, answered in order (see LocalizeBatchRequest): a
  // tracked batch runs as one track on one thread, an untracked one is shared over the pool. The
  // first scan that fails fails the call, its error naming scans[i]. `request` and `response` must
  // stay valid until `done`. Errors as Localize, and INVALID_ARGUMENT for more than kMaxBatchScans.
  void LocalizeBatch(const RequestContext& ctx, const v1::LocalizeBatchRequest* request,
                     v1::LocalizeBatchResponse* response, Done done);

  // Trains a new model of input.site() on the training pool, stores it (with --model-dir), swaps
  // it in, and then calls `done`; requests in flight finish on the old model. `response` must stay
  // valid until `done`. Errors: INVALID_ARGUMENT, ABORTED (the site is already training),
  // RESOURCE_EXHAUSTED (every training slot is taken), and the core's training errors.
  void Train(const RequestContext& ctx, TrainingInput input, v1::TrainResponse* response, Done done);

  // The Train check a stream makes as soon as its header arrives, before the upload.
  Status AuthorizeTrain(const RequestContext& ctx, std::string_view site) const;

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

  // Counts and logs a request an edge refused before it reached a method here (a body that is not
  // JSON, a malformed Train stream), so metrics and the log see every answer.
  void RecordRefused(const RequestContext& ctx, const char* method, const Status& status) const {
    Finish(ctx, method, "", status);
  }

  const ServiceCore& core() const { return core_; }

 private:
  Status CheckBatch(const RequestContext& ctx, const v1::LocalizeBatchRequest& request);
  Status RunTraining(const RequestContext& ctx, const std::string& site,
                     std::vector<LabelledScan> scans, TrainOptions options, bool keep_failed,
                     v1::TrainResponse* response);
  void Finish(const RequestContext& ctx, const char* method, std::string_view site_label,
              const Status& status) const;

  // Training slots are counted here, not by the training pool's idle threads: a pool thread is
  // still busy for a moment after it answers, and a Train sent right after the previous one
  // finished would be refused. At most train_pool->threads() are taken.
  bool TryTakeTrainingSlot();
  void ReleaseTrainingSlot() { trainings_running_.fetch_sub(1, std::memory_order_acq_rel); }

  const ServiceCore core_;
  std::atomic<int> trainings_running_{0};
};

// A fresh request id ("5f3a9c1e-000042"), unique within the process and unlikely across replicas.
std::string NewRequestId();

// `candidate` if it is a usable client-supplied request id (1-64 of [A-Za-z0-9._-]), else a new one.
std::string RequestIdOrNew(std::string_view candidate);

}  // namespace fabloc::server
