// LocalizerService: the RPC implementations shared by gRPC and HTTP.
#include "server/localizer_service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <utility>
#include <vector>

#include "core/csv_dataset.h"
#include "core/track_replay.h"
#include "core/track_session.h"
#include "server/error_reason.h"
#include "server/page_token.h"
#include "server/proto_convert.h"
#include "server/request_validation.h"

namespace fabloc::server {
namespace {

using Clock = Dispatcher::Clock;

constexpr uint32_t kDefaultPlacesPageSize = 1000;
constexpr uint32_t kMaxPlacesPageSize = 10000;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Logs training progress at most every few seconds per stage.
ProgressFn ThrottledProgress(std::string request_id, std::string site) {
  struct State {
    std::string stage;
    Clock::time_point last;
  };
  auto state = std::make_shared<State>();
  return [state, request_id = std::move(request_id), site = std::move(site)](
             const std::string& stage, size_t done, size_t total) {
    const Clock::time_point now = Clock::now();
    if (stage == state->stage && done != total && now - state->last < std::chrono::seconds(5)) {
      return;
    }
    state->stage = stage;
    state->last = now;
    spdlog::info("[{}] site '{}': training: {} {}/{}", request_id, site, stage, done, total);
  };
}

// Whether a batch's scan that failed with `status` fails alone (its answer left empty, its error
// listed) rather than failing the call: the scan's own content was wrong or useless here. Errors
// of the site, the caller or the server are the same for every scan and fail the call.
bool IsScanError(const Status& status) {
  return status.code() == StatusCode::kInvalidArgument || status.reason() == reason::kNoKnownAccessPoint;
}

// A tracked batch's answers revised as a replayed log (LocalizeBatchRequest.replay): the answered
// scans in order, each starting a segment where its track restarted.
void ReplayAnswers(const v1::LocalizeBatchRequest& request, v1::LocalizeBatchResponse* response) {
  std::vector<ReplayedScan> scans;
  std::vector<int> answered;
  for (int i = 0; i < response->answers_size(); ++i) {
    const v1::LocalizeResponse& answer = response->answers(i);
    if (!answer.has_location()) continue;
    const v1::Location& at = answer.location();
    scans.push_back(ReplayedScan{Location{at.building(), at.floor(), at.x(), at.y()}, answer.accuracy_m(),
                                 request.scans(i).timestamp_ms(), answered.empty() || answer.has_track_reset()});
    answered.push_back(i);
  }
  ReplayTrack(&scans);
  for (size_t k = 0; k < scans.size(); ++k) {
    v1::Location* at = response->mutable_answers(answered[k])->mutable_location();
    at->set_x(scans[k].location.x);
    at->set_y(scans[k].location.y);
  }
}

// A tracked batch's first track_token is the batch's, not one scan's: refusing it refuses the call
// (as for a single Localize), rather than every scan of the track one by one.
Status CheckFirstTrackToken(const ServiceCore& core, const v1::LocalizeBatchRequest& request) {
  const std::string& token = request.scans(0).track_token();
  if (token.empty()) return Status::Ok();
  ModelHandle handle = core.registry->Find(request.site());
  if (handle == nullptr) return Status::Ok();  // the scans fail on the site, as single calls do
  StatusOr<TrackToken> read = ReadTrackToken(*handle->model, request.site(), handle->version, token);
  return read.ok() ? Status::Ok() : read.status().WithContext("scans[0]");
}

}  // namespace

std::string NewRequestId() {
  static const uint32_t prefix = std::random_device{}();
  static std::atomic<uint64_t> counter{0};
  static constexpr char kHex[] = "0123456789abcdef";
  // "%08x-%06llx", written by hand: every request without an id of its own takes one.
  uint64_t n = counter.fetch_add(1, std::memory_order_relaxed);
  char count[16];
  int digits = 0;
  do {
    count[digits++] = kHex[n & 0xf];
    n >>= 4;
  } while (n != 0);
  while (digits < 6) count[digits++] = '0';
  std::string id(9 + static_cast<size_t>(digits), '-');
  for (int i = 0; i < 8; ++i) id[static_cast<size_t>(i)] = kHex[(prefix >> (28 - 4 * i)) & 0xf];
  for (int i = 0; i < digits; ++i) id[9 + static_cast<size_t>(i)] = count[digits - 1 - i];
  return id;
}

std::string RequestIdOrNew(std::string_view candidate) {
  if (candidate.empty() || candidate.size() > 64) return NewRequestId();
  for (char c : candidate) {
    bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
              c == '.' || c == '_' || c == '-';
    if (!ok) return NewRequestId();
  }
  return std::string(candidate);
}

void LocalizerService::Finish(const RequestContext& ctx, const char* method,
                              std::string_view site_label, const Status& status) const {
  const double seconds = SecondsSince(ctx.start);
  core_.metrics->Record(ctx.protocol, method, site_label, status.code(), seconds);
  if (status.ok()) {
    spdlog::debug("[{}] {} {} site={} OK {:.3f} ms", ctx.request_id, ctx.protocol, method,
                  site_label, seconds * 1e3);
  } else if (status.code() == StatusCode::kInternal || status.code() == StatusCode::kDataLoss) {
    spdlog::error("[{}] {} {} site={} {} {:.3f} ms", ctx.request_id, ctx.protocol, method,
                  site_label, status.ToString(), seconds * 1e3);
  } else {
    spdlog::info("[{}] {} {} site={} {} {:.3f} ms", ctx.request_id, ctx.protocol, method,
                 site_label, status.ToString(), seconds * 1e3);
  }
}

namespace {

// The model serving `site` for a caller allowed to localize there; NOT_FOUND or UNAVAILABLE when
// there is none. Once the site is known to exist, serving or not, `response` names it: that is the
// request's metrics label, so that a site without a model has its refusals counted under its name.
StatusOr<ModelHandle> ServingModel(const ServiceCore& core, const RequestContext& ctx,
                                   const std::string& site, v1::LocalizeResponse* response) {
  FABLOC_RETURN_IF_ERROR(ValidateSiteName(site));
  FABLOC_RETURN_IF_ERROR(core.auth->Authorize(ctx.authorization, Scope::kLocalize, site));
  ModelHandle handle = core.registry->Find(site);
  if (handle != nullptr) {
    response->set_site(site);
    return handle;
  }
  std::optional<SiteSnapshot> snap = core.registry->Get(site);
  if (!snap) {
    return Status::NotFound("site '" + site + "' does not exist").WithReason(reason::kSiteNotFound);
  }
  response->set_site(site);
  if (snap->state == SiteState::kTraining) {
    return Status::Unavailable("site '" + site + "' has no model yet: its first training is running")
        .WithReason(reason::kSiteNotServing);
  }
  return Status::Unavailable("site '" + site + "' has no servable model: " + snap->error)
      .WithReason(reason::kSiteNotServing);
}

// The answer to checked readings on a serving model: a request with a track_token or a
// timestamp_ms, or any request with `track`, is answered in its track.
Status AnswerScan(const ModelHandle& handle, const std::string& site,
                  const std::vector<Reading>& readings, const LocalizeOptions& options,
                  const std::string& track_token, int64_t timestamp_ms, bool track,
                  v1::LocalizeResponse* response) {
  response->set_model_version(handle->version);
  // Without one known access point the posterior is the prior: any place it named would be a guess.
  auto no_known_access_point = [&] {
    return Status::NotFound("site '" + site + "' knows none of the " + std::to_string(readings.size()) +
                            " access points of this scan (version " + handle->version +
                            " of its model); no location can be given")
        .WithReason(reason::kNoKnownAccessPoint);
  };
  if (!track && track_token.empty() && timestamp_ms == 0) {
    StatusOr<LocalizeResult> result = handle->model->Localize(readings, options);
    if (!result.ok()) return result.status();
    if (result->known_readings == 0) return no_known_access_point();
    LocalizeResultToProto(*result, response);
    return Status::Ok();
  }
  TrackScan scan;
  scan.site = site;
  scan.model_version = handle->version;
  scan.token = track_token;
  scan.timestamp_ms = timestamp_ms;
  scan.now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                    std::chrono::system_clock::now().time_since_epoch())
                    .count();
  StatusOr<TrackStep> step = LocalizeInTrack(*handle->model, scan, readings, options);
  if (!step.ok()) return step.status();
  if (step->result.known_readings == 0) return no_known_access_point();
  TrackStepToProto(*step, response);
  return Status::Ok();
}

}  // namespace

Status LocalizerService::RunLocalize(const ServiceCore& core, const RequestContext& ctx,
                                     const v1::LocalizeRequest& request, v1::LocalizeResponse* response,
                                     bool track) {
  const std::string& site = request.site();
  StatusOr<ModelHandle> handle = ServingModel(core, ctx, site, response);
  if (!handle.ok()) return handle.status();
  StatusOr<LocalizeOptions> options = LocalizeOptionsFromProto(request);
  if (!options.ok()) return options.status();
  StatusOr<std::vector<Reading>> readings = ReadingsFromProto(request.readings(), "", false);
  if (!readings.ok()) return readings.status();
  return AnswerScan(*handle, site, *readings, *options, request.track_token(), request.timestamp_ms(),
                    track, response);
}

Status LocalizerService::RunLocalize(const ServiceCore& core, const RequestContext& ctx,
                                     const LocalizeScan& scan, v1::LocalizeResponse* response) {
  StatusOr<ModelHandle> handle = ServingModel(core, ctx, scan.site, response);
  if (!handle.ok()) return handle.status();
  return AnswerScan(*handle, scan.site, scan.readings, scan.options, scan.track_token,
                    scan.timestamp_ms, false, response);
}

Status LocalizerService::CheckBatch(const RequestContext& ctx, const v1::LocalizeBatchRequest& request) {
  FABLOC_RETURN_IF_ERROR(ValidateSiteName(request.site()));
  FABLOC_RETURN_IF_ERROR(core_.auth->Authorize(ctx.authorization, Scope::kLocalize, request.site()));
  if (request.scans_size() == 0) return Status::InvalidArgument("scans: empty; a batch needs at least one scan");
  if (request.replay() && !request.track()) {
    return Status::InvalidArgument("replay: a batch is replayed as one track; set track: true with it");
  }
  if (request.scans_size() > static_cast<int>(kMaxBatchScans)) {
    return Status::InvalidArgument("scans: " + std::to_string(request.scans_size()) + " scans; a batch may have at most " +
                                   std::to_string(kMaxBatchScans));
  }
  for (int i = 0; i < request.scans_size(); ++i) {
    const std::string& scan_site = request.scans(i).site();
    if (!scan_site.empty() && scan_site != request.site()) {
      return Status::InvalidArgument("scans[" + std::to_string(i) + "].site: '" + scan_site.substr(0, 64) +
                                     "' differs from the batch's site '" + request.site() + "'");
    }
    if (request.track() && i > 0 && !request.scans(i).track_token().empty()) {
      return Status::InvalidArgument("scans[" + std::to_string(i) +
                                     "].track_token: only the first scan of a tracked batch may carry one; "
                                     "each later scan continues the one before");
    }
  }
  return Status::Ok();
}

void LocalizerService::LocalizeBatch(const RequestContext& ctx, const v1::LocalizeBatchRequest* request,
                                     v1::LocalizeBatchResponse* response, Done done) {
  Status checked = CheckBatch(ctx, *request);
  if (!checked.ok()) {
    Finish(ctx, "LocalizeBatch", "", checked);
    done(checked);
    return;
  }
  const int n = request->scans_size();
  for (int i = 0; i < n; ++i) response->add_answers();
  // A track runs in order on one pool thread; independent scans are spread over the pool in
  // contiguous shares, each answered into its own slots. A share's scan errors stay its own until
  // the last share ends, then go out in share order, so by index.
  const int shares = request->track() ? 1 : std::max(1, std::min(n, core_.localize_pool->threads()));
  struct Share {
    Status status;
    std::vector<v1::ScanError> scan_errors;
  };
  struct Batch {
    RequestContext ctx;
    const v1::LocalizeBatchRequest* request;
    v1::LocalizeBatchResponse* response;
    Done done;
    std::atomic<int> pending;
    std::vector<Share> shares;
  };
  auto batch = std::make_shared<Batch>();
  batch->ctx = ctx;
  batch->request = request;
  batch->response = response;
  batch->done = std::move(done);
  batch->pending.store(shares);
  batch->shares.resize(static_cast<size_t>(shares));
  auto finish_share = [this, batch](int share, const Status& s) {
    batch->shares[static_cast<size_t>(share)].status = s;
    if (batch->pending.fetch_sub(1, std::memory_order_acq_rel) != 1) return;
    Status first = Status::Ok();
    for (Share& done_share : batch->shares) {
      if (!done_share.status.ok()) {
        first = done_share.status;
        break;
      }
      for (v1::ScanError& e : done_share.scan_errors) *batch->response->add_errors() = std::move(e);
    }
    if (!first.ok()) batch->response->Clear();
    Finish(batch->ctx, "LocalizeBatch", first.ok() ? batch->request->site() : "", first);
    batch->done(first);
  };
  for (int share = 0; share < shares; ++share) {
    const int begin = static_cast<int>(static_cast<int64_t>(n) * share / shares);
    const int end = static_cast<int>(static_cast<int64_t>(n) * (share + 1) / shares);
    Status queued = core_.localize_pool->Submit(ctx.deadline, [this, batch, share, begin, end,
                                                               finish_share](const Status& admission) {
      if (!admission.ok()) return finish_share(share, admission);
      const v1::LocalizeBatchRequest& req = *batch->request;
      if (req.track()) {
        Status token = CheckFirstTrackToken(core_, req);
        if (!token.ok()) return finish_share(share, token);
      }
      std::vector<v1::ScanError>& scan_errors = batch->shares[static_cast<size_t>(share)].scan_errors;
      std::string track_token = req.track() ? req.scans(0).track_token() : "";
      v1::LocalizeRequest one;
      for (int i = begin; i < end; ++i) {
        one = req.scans(i);
        one.set_site(req.site());
        if (req.track()) one.set_track_token(track_token);
        v1::LocalizeResponse* answer = batch->response->mutable_answers(i);
        Status s = RunLocalize(core_, batch->ctx, one, answer, req.track());
        if (s.ok()) {
          if (req.track()) track_token = answer->track_token();
          continue;
        }
        s = s.WithContext("scans[" + std::to_string(i) + "]");
        if (!IsScanError(s)) return finish_share(share, s);
        answer->Clear();
        v1::ScanError& e = scan_errors.emplace_back();
        e.set_index(i);
        e.set_code(StatusCodeName(s.code()));
        e.set_reason(ReasonOf(s));
        e.set_message(s.message());
      }
      if (req.replay()) ReplayAnswers(req, batch->response);
      finish_share(share, Status::Ok());
    });
    if (!queued.ok()) {
      if (queued.code() == StatusCode::kResourceExhausted) queued = queued.WithReason(reason::kQueueFull);
      finish_share(share, queued);
    }
  }
}

template <typename Run>
void LocalizerService::Dispatch(const RequestContext& ctx, v1::LocalizeResponse* response, Run run,
                                Done done) {
  auto answer = [this](const RequestContext& ctx, v1::LocalizeResponse* response, const Run& run,
                       const Status& admission) {
    Status s = admission.ok() ? run(ctx, response) : admission;
    Finish(ctx, "Localize", response->site(), s);
    return s;
  };
  // An idle pool runs the request on this thread: handing it to a pool thread only to wait for
  // it costs more than the answer. Admission and deadline are the pool's as for Submit.
  if (core_.localize_pool->TryRunHere(ctx.deadline, [&](const Status& admission) {
        done(answer(ctx, response, run, admission));
      })) {
    return;
  }
  struct Call {
    RequestContext ctx;
    v1::LocalizeResponse* response;
    Run run;
    Done done;
  };
  auto call = std::make_shared<Call>(Call{ctx, response, std::move(run), std::move(done)});
  Status queued = core_.localize_pool->Submit(ctx.deadline, [answer, call](const Status& admission) {
    call->done(answer(call->ctx, call->response, call->run, admission));
  });
  if (!queued.ok()) {
    if (queued.code() == StatusCode::kResourceExhausted) queued = queued.WithReason(reason::kQueueFull);
    Finish(call->ctx, "Localize", "", queued);
    call->done(queued);
  }
}

void LocalizerService::Localize(const RequestContext& ctx, const v1::LocalizeRequest* request,
                                v1::LocalizeResponse* response, Done done) {
  Dispatch(ctx, response,
           [this, request](const RequestContext& call_ctx, v1::LocalizeResponse* out) {
             return RunLocalize(core_, call_ctx, *request, out);
           },
           std::move(done));
}

void LocalizerService::Localize(const RequestContext& ctx, const LocalizeScan* scan,
                                v1::LocalizeResponse* response, Done done) {
  Dispatch(ctx, response,
           [this, scan](const RequestContext& call_ctx, v1::LocalizeResponse* out) {
             return RunLocalize(core_, call_ctx, *scan, out);
           },
           std::move(done));
}

StatusOr<TrainGrant> LocalizerService::AuthorizeTrain(const RequestContext& ctx,
                                                      std::string_view site) const {
  FABLOC_RETURN_IF_ERROR(ValidateSiteName(site, "header.site"));
  FABLOC_RETURN_IF_ERROR(core_.auth->Authorize(ctx.authorization, Scope::kAdmin, site));
  return TrainGrant(std::string(site));
}

void LocalizerService::Train(const RequestContext& ctx, const TrainGrant& grant,
                             TrainingInput input, v1::TrainResponse* response, Done done,
                             TrainObserver observer) {
  struct Job {
    RequestContext ctx;
    TrainingInput input;
    TrainOptions options;
    v1::TrainResponse* response;
    Done done;
    TrainObserver observer;
    std::unique_ptr<TrainingLease> lease;
  };
  auto job = std::make_shared<Job>(
      Job{ctx, std::move(input), {}, response, std::move(done), std::move(observer), nullptr});
  const std::string site = grant.site();
  const std::string label = core_.registry->Find(site) ? site : "";
  Status checked = [&]() -> Status {
    if (!job->input.has_header()) {
      return Status::InvalidArgument("header: missing; a Train call needs header.site");
    }
    if (job->input.site() != site) {
      return Status::InvalidArgument("header.site: '" + job->input.site().substr(0, 64) +
                                     "' is not the site this call was authorized for, '" + site + "'");
    }
    StatusOr<TrainOptions> options = TrainOptionsFromProto(job->input.options());
    if (!options.ok()) return options.status();
    job->options = std::move(*options);
    if (job->input.scans().size() < 2) {
      return Status::InvalidArgument("scans: " + std::to_string(job->input.scans().size()) +
                                     " given; training needs at least 2 labelled scans");
    }
    StatusOr<std::unique_ptr<TrainingLease>> lease = core_.trainings->Admit(site, false);
    if (!lease.ok()) return lease.status();
    job->lease = std::move(*lease);
    return Status::Ok();
  }();
  if (!checked.ok()) {
    Finish(ctx, "Train", label, checked);
    job->done(checked);
    return;
  }
  const int ahead = job->lease->ahead_at_admission();
  if (ahead > 0) {
    spdlog::info("[{}] site '{}': training queued behind {} other(s)", ctx.request_id, site, ahead);
  }
  if (job->observer.queued) job->observer.queued(ahead);
  Status queued = core_.train_pool->Submit([this, job, site](const Status& admission) {
    Status s = admission;
    if (s.ok()) s = job->lease->AwaitSlot(job->ctx.deadline, job->observer.cancelled);
    if (s.ok()) {
      if (job->observer.started) job->observer.started(job->lease->waited());
      s = RunTraining(job->ctx, job->lease.get(), std::move(job->input.scans()),
                      std::move(job->options), job->response);
    }
    job->lease.reset();  // the slot and the site are free before the client hears the answer
    Finish(job->ctx, "Train", core_.registry->Find(site) ? site : "", s);
    job->done(s);
  });
  if (!queued.ok()) {
    job->lease.reset();
    Finish(ctx, "Train", label, queued);
    job->done(queued);
  }
}

Status LocalizerService::RunTraining(const RequestContext& ctx, TrainingLease* lease,
                                     std::vector<LabelledScan> scans, TrainOptions options,
                                     v1::TrainResponse* response) {
  const std::string& site = lease->site();
  const Clock::time_point start = Clock::now();
  const size_t scan_count = scans.size();
  options.threads = core_.train_threads;
  options.progress = ThrottledProgress(ctx.request_id, site);
  if (options.detector) {
    spdlog::info("[{}] site '{}': training on {} scans (pzge {}, pzgne {})", ctx.request_id, site,
                 scan_count, options.detector->pzge, options.detector->pzgne);
  } else {
    spdlog::info("[{}] site '{}': training on {} scans, tuning pzge/pzgne", ctx.request_id, site,
                 scan_count);
  }
  StatusOr<std::shared_ptr<const SiteModel>> model = SiteModel::Train(scans, options);
  std::vector<LabelledScan>().swap(scans);  // the scans are no longer needed; free them now
  if (!model.ok()) {
    Status s = model.status().WithContext("training site '" + site + "'");
    lease->RecordFailure(s);
    return s;
  }
  Stage("train:trained", site);
  StatusOr<std::string> version = lease->Commit(*model);
  if (!version.ok()) return version.status();
  const double seconds = SecondsSince(start);
  if (lease->installed()) {
    spdlog::info("[{}] site '{}': version {} serving ({} places, {} access points, {:.1f} s)",
                 ctx.request_id, site, *version, (*model)->info().places,
                 (*model)->info().access_points, seconds);
  } else {
    spdlog::warn("[{}] site '{}': version {} stored, but a newer version already serves; kept it",
                 ctx.request_id, site, *version);
  }
  if (response != nullptr) {
    if (std::optional<SiteSnapshot> snap = core_.registry->Get(site)) {
      SiteToProto(*snap, response->mutable_site());
    }
    response->set_scans(static_cast<uint32_t>(scan_count));
    response->set_train_seconds(seconds);
  }
  return Status::Ok();
}

Status LocalizerService::ListSites(const RequestContext& ctx, const v1::ListSitesRequest&,
                                   v1::ListSitesResponse* response) {
  Status s = core_.auth->Authorize(ctx.authorization, Scope::kLocalize, "");
  if (s.ok()) {
    for (const SiteSnapshot& snap : core_.registry->List()) SiteToProto(snap, response->add_sites());
  }
  Finish(ctx, "ListSites", "", s);
  return s;
}

Status LocalizerService::GetSite(const RequestContext& ctx, const v1::GetSiteRequest& request,
                                 v1::Site* response) {
  std::optional<SiteSnapshot> snap;
  Status s = [&]() -> Status {
    FABLOC_RETURN_IF_ERROR(ValidateSiteName(request.site()));
    FABLOC_RETURN_IF_ERROR(core_.auth->Authorize(ctx.authorization, Scope::kLocalize, ""));
    snap = core_.registry->Get(request.site());
    if (!snap) {
      return Status::NotFound("site '" + request.site() + "' does not exist")
          .WithReason(reason::kSiteNotFound);
    }
    SiteToProto(*snap, response);
    return Status::Ok();
  }();
  Finish(ctx, "GetSite", snap ? request.site() : "", s);
  return s;
}

Status LocalizerService::ListPlaces(const RequestContext& ctx, const v1::ListPlacesRequest& request,
                                    v1::ListPlacesResponse* response) {
  bool known = false;
  Status s = [&]() -> Status {
    const std::string& site = request.site();
    FABLOC_RETURN_IF_ERROR(ValidateSiteName(site));
    FABLOC_RETURN_IF_ERROR(core_.auth->Authorize(ctx.authorization, Scope::kLocalize, ""));
    if (request.page_size() < 0) {
      return Status::InvalidArgument("page_size: " + std::to_string(request.page_size()) +
                                     " is negative; give 0 for the default or a positive size");
    }
    ModelHandle handle = core_.registry->Find(site);
    if (handle == nullptr) {
      std::optional<SiteSnapshot> snap = core_.registry->Get(site);
      if (!snap) return Status::NotFound("site '" + site + "' does not exist");
      known = true;
      return Status::Unavailable("site '" + site + "' has no model yet, so no places");
    }
    known = true;
    const std::vector<Location>& places = handle->model->place_locations();
    const uint32_t total = static_cast<uint32_t>(places.size());
    uint32_t first = 0;
    if (!request.page_token().empty()) {
      StatusOr<uint32_t> offset = DecodePageToken(request.page_token(), handle->version, total, "page_token");
      if (!offset.ok()) return offset.status();
      first = *offset;
    }
    const uint32_t size = request.page_size() == 0 ? kDefaultPlacesPageSize
                                                   : std::min<uint32_t>(request.page_size(), kMaxPlacesPageSize);
    const uint32_t last = std::min(total, first + size);
    response->mutable_places()->Reserve(static_cast<int>(last - first));
    for (uint32_t id = first; id < last; ++id) {
      v1::Place* place = response->add_places();
      place->set_place_id(id);
      LocationToProto(places[id], place->mutable_location());
    }
    if (last < total) response->set_next_page_token(EncodePageToken(handle->version, last));
    response->set_model_version(handle->version);
    response->set_total_size(total);
    return Status::Ok();
  }();
  Finish(ctx, "ListPlaces", known ? request.site() : "", s);
  return s;
}

Status LocalizerService::DeleteSite(const RequestContext& ctx, const v1::DeleteSiteRequest& request,
                                    v1::DeleteSiteResponse*) {
  const std::string& site = request.site();
  bool known = false;
  Status s = [&]() -> Status {
    FABLOC_RETURN_IF_ERROR(ValidateSiteName(site));
    FABLOC_RETURN_IF_ERROR(core_.auth->Authorize(ctx.authorization, Scope::kAdmin, site));
    // From here to EndDelete no training of the site starts and no model of it is installed, so
    // the check, the files and the registry entry go together.
    FABLOC_RETURN_IF_ERROR(core_.registry->BeginDelete(site));
    bool removed = false;
    Status deleted = [&]() -> Status {
      const bool loaded = core_.registry->Get(site).has_value();
      const bool stored = core_.store != nullptr && core_.store->HasSite(site);
      if (!loaded && !stored) {
        return Status::NotFound("site '" + site + "' does not exist").WithReason(reason::kSiteNotFound);
      }
      known = true;
      Stage("delete:begun", site);
      if (stored) {
        Status files = core_.store->DeleteSite(site);
        if (!files.ok() && files.code() != StatusCode::kNotFound) {
          return files.WithReason(reason::kStorageFailed);
        }
      }
      removed = true;
      return Status::Ok();
    }();
    core_.registry->EndDelete(site, removed);
    if (deleted.ok()) spdlog::info("[{}] site '{}': deleted", ctx.request_id, site);
    return deleted;
  }();
  Finish(ctx, "DeleteSite", known ? site : "", s);
  return s;
}

Status LocalizerService::TrainDefaultSite(const std::string& site, const std::string& csv_path,
                                          const v1::TrainOptions& proto_options) {
  FABLOC_RETURN_IF_ERROR(ValidateSiteName(site, "--default-site"));
  if (core_.registry->Find(site) != nullptr) {
    spdlog::info("site '{}': serving its stored model; not training it from {}", site, csv_path);
    return Status::Ok();
  }
  StatusOr<TrainOptions> options = TrainOptionsFromProto(proto_options);
  if (!options.ok()) return options.status().WithContext("--default-site " + site);
  StatusOr<std::unique_ptr<TrainingLease>> admitted = core_.trainings->Admit(site, true);
  if (!admitted.ok()) return admitted.status().WithContext("--default-site " + site);
  std::shared_ptr<TrainingLease> lease = std::move(*admitted);
  RequestContext ctx;
  ctx.request_id = "startup-" + site;
  ctx.protocol = "startup";
  Status queued = core_.train_pool->Submit([this, ctx, lease, csv_path, train_options = *options](
                                               const Status& admission) mutable {
    Status s = admission;
    if (s.ok()) s = lease->AwaitSlot(Clock::time_point::max());
    if (s.ok()) {
      spdlog::info("[{}] site '{}': reading {}", ctx.request_id, lease->site(), csv_path);
      StatusOr<std::vector<LabelledScan>> scans = LoadUjiCsvFile(csv_path);
      s = scans.ok() ? RunTraining(ctx, lease.get(), std::move(*scans), train_options, nullptr)
                     : scans.status();
    }
    if (!s.ok()) {
      lease->RecordFailure(s);
      spdlog::error("[{}] site '{}': {}", ctx.request_id, lease->site(), s.ToString());
    }
    lease.reset();
  });
  if (!queued.ok()) lease->RecordFailure(queued);
  return queued;
}

Readiness LocalizerService::CheckReadiness() const {
  Readiness readiness;
  readiness.sites = core_.registry->List();
  for (const SiteSnapshot& snap : readiness.sites) {
    readiness.ready &= snap.state == SiteState::kServing ||
                       (snap.state == SiteState::kTraining && !snap.blocks_readiness);
  }
  return readiness;
}

}  // namespace fabloc::server
