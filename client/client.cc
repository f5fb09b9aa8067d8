// NewClient: picks the transport.
#include "client/client.h"

#include "client/grpc_client.h"
#include "client/http_client.h"

namespace fabloc::client {

const char* ProtocolName(Protocol protocol) {
  return protocol == Protocol::kGrpc ? "grpc" : "http";
}

StatusOr<std::unique_ptr<Client>> NewClient(Protocol protocol, const ClientOptions& options) {
  if (protocol == Protocol::kGrpc) {
    StatusOr<std::unique_ptr<GrpcClient>> client = GrpcClient::Create(options);
    if (!client.ok()) return client.status();
    return std::unique_ptr<Client>(std::move(client).value());
  }
  StatusOr<std::unique_ptr<HttpClient>> client = HttpClient::Create(options);
  if (!client.ok()) return client.status();
  return std::unique_ptr<Client>(std::move(client).value());
}

}  // namespace fabloc::client
