// GrpcService: fabloc.v1.Localizer over gRPC's callback API, translating to LocalizerService.
//
// Unary calls never block a gRPC thread on a model: Localize hands its work to the localize
// dispatcher and finishes the call from the pool thread. Train is a client stream read with a
// reactor (header, then batches of scans); it is authorized as soon as the header arrives and
// answered once the new model is stored and serving. The "authorization" and "x-request-id"
// metadata feed the RequestContext; the call's deadline bounds its time in the queue. Each answer
// carries the request id back as "x-request-id" initial metadata.
#pragma once

#include <grpcpp/grpcpp.h>

#include "fabloc/v1/localizer.grpc.pb.h"
#include "server/localizer_service.h"

namespace fabloc::server {

// Thread-safe. The LocalizerService must outlive it.
class GrpcService final : public v1::Localizer::CallbackService {
 public:
  explicit GrpcService(LocalizerService* service) : service_(service) {}

  grpc::ServerUnaryReactor* Localize(grpc::CallbackServerContext* context,
                                     const v1::LocalizeRequest* request,
                                     v1::LocalizeResponse* response) override;
  grpc::ServerUnaryReactor* LocalizeBatch(grpc::CallbackServerContext* context,
                                          const v1::LocalizeBatchRequest* request,
                                          v1::LocalizeBatchResponse* response) override;
  grpc::ServerReadReactor<v1::TrainRequest>* Train(grpc::CallbackServerContext* context,
                                                   v1::TrainResponse* response) override;
  grpc::ServerUnaryReactor* ListSites(grpc::CallbackServerContext* context,
                                      const v1::ListSitesRequest* request,
                                      v1::ListSitesResponse* response) override;
  grpc::ServerUnaryReactor* GetSite(grpc::CallbackServerContext* context,
                                    const v1::GetSiteRequest* request, v1::Site* response) override;
  grpc::ServerUnaryReactor* DeleteSite(grpc::CallbackServerContext* context,
                                       const v1::DeleteSiteRequest* request,
                                       v1::DeleteSiteResponse* response) override;
  grpc::ServerUnaryReactor* ListPlaces(grpc::CallbackServerContext* context,
                                       const v1::ListPlacesRequest* request,
                                       v1::ListPlacesResponse* response) override;

  // The RequestContext of a call: its metadata and deadline.
  static RequestContext ContextOf(grpc::CallbackServerContext* context);

 private:
  LocalizerService* const service_;
};

}  // namespace fabloc::server
