// Client: the operations of fabloc's Localizer service, over gRPC or over the HTTP/JSON facade.
//
// Both transports take and return the same proto messages (fabloc/v1/localizer.proto), so a caller
// can switch protocol without changing anything else. Every failure comes back as a fabloc::Status:
// the server's own code and message when it answered, UNAVAILABLE naming the address when it could
// not be reached, DEADLINE_EXCEEDED when the timeout ran out.
//
//   ClientOptions options;
//   options.address = "127.0.0.1:50051";
//   auto client = fabloc::client::NewClient(Protocol::kGrpc, options);
//   fabloc::v1::LocalizeRequest request;  ...
//   StatusOr<fabloc::v1::LocalizeResponse> answer = (*client)->Localize(request);
#pragma once

#include <chrono>
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/scan.h"
#include "core/status.h"
#include "fabloc/v1/localizer.pb.h"

namespace fabloc::client {

enum class Protocol { kGrpc, kHttp };

// "grpc" or "http".
const char* ProtocolName(Protocol protocol);

struct ClientOptions {
  // "host:port". For HTTP an "http://" or "https://" prefix is accepted ("https://" turns TLS on).
  std::string address = "127.0.0.1:50051";
  // Sent as "authorization: Bearer <token>" (gRPC metadata or HTTP header) when not empty.
  std::string token;
  // TLS. When `tls` is set, `tls_ca_file` (PEM) names the roots that sign the server's certificate
  // (empty: the system's roots). `tls_server_name` overrides the name checked in the certificate
  // (empty: the host part of `address`).
  bool tls = false;
  std::string tls_ca_file;
  std::string tls_server_name;
  // Deadline of each call except Train.
  std::chrono::milliseconds timeout{10'000};
  // Deadline of a whole Train call (upload plus the server's training).
  std::chrono::milliseconds train_timeout{30 * 60'000};
  // How long to wait for a connection before a call fails with UNAVAILABLE.
  std::chrono::milliseconds connect_timeout{3'000};
};

// Progress of a Train upload: scans sent so far, scans in all. Called on the calling thread.
using TrainProgressFn = std::function<void(size_t sent, size_t total)>;

struct TrainCall {
  std::string site;
  fabloc::v1::TrainOptions options;
  // Scans per streamed message (gRPC). HTTP sends one request body.
  size_t batch_size = 500;
  TrainProgressFn progress;  // optional
};

// Thread-safe: calls may be made from any number of threads at once (see each implementation for
// how they share connections).
class Client {
 public:
  virtual ~Client() = default;

  virtual Protocol protocol() const = 0;
  virtual const std::string& address() const = 0;

  // Errors: NOT_FOUND for an unknown site, INVALID_ARGUMENT for a bad scan (the server's message).
  virtual StatusOr<fabloc::v1::LocalizeResponse> Localize(
      const fabloc::v1::LocalizeRequest& request) = 0;

  // Many scans in one call, answered in order (with request.track(): as one track).
  virtual StatusOr<fabloc::v1::LocalizeBatchResponse> LocalizeBatch(
      const fabloc::v1::LocalizeBatchRequest& request) = 0;

  // Uploads `scans` and waits until the server has trained (and saved) the new model.
  virtual StatusOr<fabloc::v1::TrainResponse> Train(const TrainCall& call,
                                                    const std::vector<LabelledScan>& scans) = 0;

  virtual StatusOr<fabloc::v1::ListSitesResponse> ListSites() = 0;

  // Errors: NOT_FOUND for an unknown site.
  virtual StatusOr<fabloc::v1::Site> GetSite(const std::string& site) = 0;

  // Errors: NOT_FOUND for an unknown site (deleting twice is an error the second time).
  virtual Status DeleteSite(const std::string& site) = 0;
};

// Makes a client for `protocol`. Errors: INVALID_ARGUMENT for a malformed address, NOT_FOUND or
// INVALID_ARGUMENT for an unreadable CA file. No connection is made until the first call.
StatusOr<std::unique_ptr<Client>> NewClient(Protocol protocol, const ClientOptions& options);

}  // namespace fabloc::client
