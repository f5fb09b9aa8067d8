// GrpcClient: the Client interface over gRPC (service fabloc.v1.Localizer).
//
// One channel (one HTTP/2 connection) carries every call; gRPC multiplexes concurrent calls on it.
// Train streams the scans in batches of TrainCall::batch_size after a header message carrying the
// site and options. Calls fail fast (no wait-for-ready): an unreachable server is UNAVAILABLE at once.
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include <grpcpp/channel.h>
#include <grpcpp/client_context.h>

#include "client/client.h"
#include "fabloc/v1/localizer.grpc.pb.h"

namespace fabloc::client {

// A channel to `options.address` with TLS and target-name override as the options say.
// Channels made with different `channel_index` values never share a TCP connection (load
// generators use several to spread calls over server threads).
// Errors: INVALID_ARGUMENT for an empty address, NOT_FOUND for an unreadable CA file.
StatusOr<std::shared_ptr<grpc::Channel>> NewGrpcChannel(const ClientOptions& options,
                                                        int channel_index = 0);

// Sets the deadline `timeout` from now and the bearer token (when any) on `context`.
void PrepareContext(const ClientOptions& options, std::chrono::milliseconds timeout,
                    grpc::ClientContext* context);

// Thread-safe.
class GrpcClient : public Client {
 public:
  static StatusOr<std::unique_ptr<GrpcClient>> Create(const ClientOptions& options);

  Protocol protocol() const override { return Protocol::kGrpc; }
  const std::string& address() const override { return options_.address; }

  StatusOr<fabloc::v1::LocalizeResponse> Localize(
      const fabloc::v1::LocalizeRequest& request) override;
  StatusOr<fabloc::v1::LocalizeBatchResponse> LocalizeBatch(
      const fabloc::v1::LocalizeBatchRequest& request) override;
  StatusOr<fabloc::v1::TrainResponse> Train(const TrainCall& call,
                                            const std::vector<LabelledScan>& scans) override;
  StatusOr<fabloc::v1::ListSitesResponse> ListSites() override;
  StatusOr<fabloc::v1::Site> GetSite(const std::string& site) override;
  Status DeleteSite(const std::string& site) override;

 private:
  GrpcClient(ClientOptions options, std::shared_ptr<grpc::Channel> channel);

  // Constant after construction.
  const ClientOptions options_;
  const std::shared_ptr<grpc::Channel> channel_;
  const std::unique_ptr<fabloc::v1::Localizer::Stub> stub_;
};

}  // namespace fabloc::client
