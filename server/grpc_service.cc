// GrpcService: the gRPC edge of the Localizer service.
#include "server/grpc_service.h"

#include <atomic>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "server/grpc_status.h"
#include "server/thread_annotations.h"

namespace fabloc::server {
namespace {

std::string_view Metadata(const grpc::CallbackServerContext* context, const char* key) {
  const auto& metadata = context->client_metadata();
  auto it = metadata.find(key);
  if (it == metadata.end()) return {};
  return std::string_view(it->second.data(), it->second.size());
}

// Reads a Train stream into a TrainingInput, then hands it to LocalizerService::Train. The call is
// authorized once, when its header arrives. While the training waits for a slot the client has the
// initial metadata "x-train-queue-position" (trainings ahead of it); the trailing metadata
// "x-train-queue-wait-ms" says how long it waited.
class TrainReactor final : public grpc::ServerReadReactor<v1::TrainRequest> {
 public:
  TrainReactor(LocalizerService* service, grpc::CallbackServerContext* context,
               v1::TrainResponse* response)
      : service_(service), context_(context), ctx_(GrpcService::ContextOf(context)),
        response_(response) {
    context->AddInitialMetadata("x-request-id", ctx_.request_id);
    StartRead(&message_);
  }

  void OnReadDone(bool ok) override {
    if (!ok) {
      // A client that went away mid-upload must not leave a model trained on part of its scans.
      if (context_->IsCancelled()) {
        Finish(grpc::Status(grpc::StatusCode::CANCELLED, "Train stream cancelled by the client"));
        return;
      }
      // The client finished its stream.
      std::optional<TrainGrant> grant;
      TrainingInput input;
      {
        MutexLock lock(&mu_);
        grant = std::move(grant_);
        input = std::move(input_);
      }
      if (!grant) {
        Status missing = Status::InvalidArgument("header: missing; a Train call needs header.site");
        service_->RecordRefused(ctx_, "Train", missing);
        Finish(ToGrpcStatus(missing));
        return;
      }
      TrainObserver observer;
      observer.queued = [this](int ahead) {
        context_->AddInitialMetadata("x-train-queue-position", std::to_string(ahead));
        StartSendInitialMetadata();
      };
      observer.started = [this](std::chrono::milliseconds waited) {
        context_->AddTrailingMetadata("x-train-queue-wait-ms", std::to_string(waited.count()));
      };
      observer.cancelled = [cancelled = cancelled_] { return cancelled->load(); };
      service_->Train(ctx_, *grant, std::move(input), response_,
                      [this](const Status& s) { Finish(ToGrpcStatus(s)); }, std::move(observer));
      return;
    }
    Status s = AddMessage();
    if (!s.ok()) {
      service_->RecordRefused(ctx_, "Train", s);
      Finish(ToGrpcStatus(s));
      return;
    }
    message_.Clear();
    StartRead(&message_);
  }

  // The client cancelled, or its deadline passed: a training still waiting for its slot gives it up.
  void OnCancel() override { cancelled_->store(true); }

  void OnDone() override { delete this; }

 private:
  // Adds the message just read to the input; the first one (the header) authorizes the call.
  Status AddMessage() FABLOC_EXCLUDES(mu_) {
    MutexLock lock(&mu_);
    const bool first = input_.messages() == 0;
    Status s = input_.AddMessage(message_);
    if (s.ok() && first) {
      StatusOr<TrainGrant> grant = service_->AuthorizeTrain(ctx_, input_.site());
      if (grant.ok()) {
        grant_.emplace(std::move(*grant));
      } else {
        s = grant.status();
      }
    }
    return s;
  }

  LocalizerService* const service_;
  grpc::CallbackServerContext* const context_;
  const RequestContext ctx_;
  v1::TrainResponse* const response_;
  v1::TrainRequest message_;
  // Consecutive reads may complete on different gRPC threads, ordered by gRPC alone: the lock
  // makes each read's writes visible to the next read and to the training that takes the input
  // (and tells ThreadSanitizer so, which cannot see gRPC's ordering).
  Mutex mu_;
  TrainingInput input_ FABLOC_GUARDED_BY(mu_);
  std::optional<TrainGrant> grant_ FABLOC_GUARDED_BY(mu_);
  // Shared with the training's observer, which may outlive this reactor by a moment.
  std::shared_ptr<std::atomic<bool>> cancelled_ = std::make_shared<std::atomic<bool>>(false);
};

}  // namespace

RequestContext GrpcService::ContextOf(grpc::CallbackServerContext* context) {
  RequestContext ctx;
  ctx.protocol = "grpc";
  ctx.request_id = RequestIdOrNew(Metadata(context, "x-request-id"));
  ctx.authorization = std::string(Metadata(context, "authorization"));
  const auto deadline = context->deadline();
  if (deadline != std::chrono::system_clock::time_point::max()) {
    const auto left = deadline - std::chrono::system_clock::now();
    ctx.deadline = ctx.start + std::chrono::duration_cast<Dispatcher::Clock::duration>(left);
  }
  return ctx;
}

namespace {

// A unary call: `handle(ctx, done)` runs with the call's RequestContext, and `done(status)` finishes
// the call (at once, or later from a pool thread). The request id goes back as initial metadata.
template <typename Handle>
grpc::ServerUnaryReactor* Unary(grpc::CallbackServerContext* context, Handle handle) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const RequestContext ctx = GrpcService::ContextOf(context);
  context->AddInitialMetadata("x-request-id", ctx.request_id);
  handle(ctx, [reactor](const Status& s) { reactor->Finish(ToGrpcStatus(s)); });
  return reactor;
}

}  // namespace

grpc::ServerUnaryReactor* GrpcService::Localize(grpc::CallbackServerContext* context,
                                                const v1::LocalizeRequest* request,
                                                v1::LocalizeResponse* response) {
  return Unary(context, [&](const RequestContext& ctx, auto done) {
    service_->Localize(ctx, request, response, std::move(done));
  });
}

grpc::ServerUnaryReactor* GrpcService::LocalizeBatch(grpc::CallbackServerContext* context,
                                                     const v1::LocalizeBatchRequest* request,
                                                     v1::LocalizeBatchResponse* response) {
  return Unary(context, [&](const RequestContext& ctx, auto done) {
    service_->LocalizeBatch(ctx, request, response, std::move(done));
  });
}

grpc::ServerReadReactor<v1::TrainRequest>* GrpcService::Train(grpc::CallbackServerContext* context,
                                                              v1::TrainResponse* response) {
  return new TrainReactor(service_, context, response);
}

grpc::ServerUnaryReactor* GrpcService::ListSites(grpc::CallbackServerContext* context,
                                                 const v1::ListSitesRequest* request,
                                                 v1::ListSitesResponse* response) {
  return Unary(context, [&](const RequestContext& ctx, auto done) {
    done(service_->ListSites(ctx, *request, response));
  });
}

grpc::ServerUnaryReactor* GrpcService::GetSite(grpc::CallbackServerContext* context,
                                               const v1::GetSiteRequest* request,
                                               v1::Site* response) {
  return Unary(context, [&](const RequestContext& ctx, auto done) {
    done(service_->GetSite(ctx, *request, response));
  });
}

grpc::ServerUnaryReactor* GrpcService::DeleteSite(grpc::CallbackServerContext* context,
                                                  const v1::DeleteSiteRequest* request,
                                                  v1::DeleteSiteResponse* response) {
  return Unary(context, [&](const RequestContext& ctx, auto done) {
    done(service_->DeleteSite(ctx, *request, response));
  });
}

grpc::ServerUnaryReactor* GrpcService::ListPlaces(grpc::CallbackServerContext* context,
                                                  const v1::ListPlacesRequest* request,
                                                  v1::ListPlacesResponse* response) {
  return Unary(context, [&](const RequestContext& ctx, auto done) {
    done(service_->ListPlaces(ctx, *request, response));
  });
}

}  // namespace fabloc::server
