// HttpClient: the Client interface over fabloc's HTTP/JSON facade (docs/openapi.yaml).
//
// Bodies are the proto3 JSON mapping of the same messages the gRPC service takes. Routes:
//   POST   /v1/sites/{site}:localize   LocalizeRequest  -> LocalizeResponse
//   POST   /v1/sites/{site}:localizeBatch  LocalizeBatchRequest -> LocalizeBatchResponse
//   POST   /v1/sites/{site}:train      TrainRequest     -> TrainResponse  (header + all scans)
//   GET    /v1/sites                                    -> ListSitesResponse
//   GET    /v1/sites/{site}                             -> Site
//   DELETE /v1/sites/{site}                             -> {}
// One persistent (keep-alive) connection per HttpClient; calls from several threads take turns on
// it. Load generators make one HttpClient per thread.
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "client/client.h"

namespace httplib {
class Client;
}

namespace fabloc::client {

// Thread-safe (calls are serialized on the one connection).
class HttpClient : public Client {
 public:
  // Errors: INVALID_ARGUMENT for an address that is not [http[s]://]host:port.
  static StatusOr<std::unique_ptr<HttpClient>> Create(const ClientOptions& options);
  ~HttpClient() override;

  Protocol protocol() const override { return Protocol::kHttp; }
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

  // Localize with a body already in JSON; the response body is left unparsed in `response_body`.
  // For load generators, which should not spend their time in JSON.
  Status LocalizeJson(const std::string& site, const std::string& json_body,
                      std::string* response_body);
  // The same for LocalizeBatch (POST :localizeBatch).
  Status LocalizeBatchJson(const std::string& site, const std::string& json_body,
                           std::string* response_body);

  // GET of any path (for /healthz, /readyz, /metrics): the status code and body, or a transport
  // error (UNAVAILABLE, DEADLINE_EXCEEDED).
  StatusOr<std::pair<int, std::string>> Get(const std::string& path);

 private:
  HttpClient(ClientOptions options, std::unique_ptr<httplib::Client> http);

  // `method` is "GET", "POST" or "DELETE". Returns the body of a 2xx response.
  StatusOr<std::string> Call(const char* method, const std::string& path, const std::string& body,
                             std::chrono::milliseconds timeout);
  // POST of a body already in JSON to `path`; the answer's body unparsed in `response_body`.
  Status PostRawJson(const std::string& path, const std::string& json_body,
                     std::string* response_body);

  const ClientOptions options_;  // constant after construction
  std::mutex mu_;                // serializes calls on http_
  const std::unique_ptr<httplib::Client> http_;
};

// "/v1/sites/" + `site` percent-encoded (so any site name makes one path segment).
std::string SitePath(const std::string& site);

}  // namespace fabloc::client
