// HttpFacade: the JSON HTTP edge of the Localizer service, on cpp-httplib. It only translates: each
// route builds the same proto request the gRPC service gets, calls LocalizerService, and writes the
// proto3 JSON mapping of the answer (lowerCamelCase out; snake_case or lowerCamelCase accepted in).
//
// Routes:
//   POST   /v1/sites/{site}:localize  LocalizeRequest JSON            -> LocalizeResponse
//   POST   /v1/sites/{site}:localizeBatch  LocalizeBatchRequest JSON  -> LocalizeBatchResponse
//   POST   /v1/sites/{site}:train     TrainBody / TrainRequest JSON,  -> TrainResponse
//                                     or text/csv (UJIIndoorLoc layout) with TrainOptions fields
//                                     as query parameters (?pzge=0.3&pzgne=0.001&seed=7)
//   GET    /v1/sites                                                  -> ListSitesResponse
//   GET    /v1/sites/{site}                                           -> Site
//   DELETE /v1/sites/{site}                                           -> {}
//   GET    /healthz   200 while the process runs
//   GET    /readyz    200 when every site is SERVING, else 503; the body lists each site's state
//   GET    /metrics   Prometheus text
// Errors: the HTTP code of the Status (http_status.h) and {"error": {"code", "reason", "message"}};
// 503 with Retry-After when a queue is full; 404 for an unknown route. A Train answer carries
// X-Train-Queue-Position and X-Train-Queue-Wait-Ms; X-Request-Timeout-Ms bounds its wait. "Authorization: Bearer <token>" feeds
// RequestContext.authorization; "X-Request-Id" is taken when usable and always echoed back.
//
// Localize runs on the shared localize dispatcher; the httplib thread that read the request waits
// for its answer. httplib is only included by http_facade.cc (never next to Eigen).
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <thread>

#include "core/status.h"
#include "server/localizer_service.h"
#include "server/tls_config.h"

namespace fabloc::server {

// One route of the facade: its method ("GET", "POST", "DELETE") and its path template, "{site}"
// standing for the site segment, written as docs/openapi.yaml writes it.
struct HttpRoute {
  const char* method;
  const char* path;
};

// Every route HttpFacade serves, in registration order. The facade registers its handlers from
// this same list, so it is exactly the served set (tests/server/openapi_test.cc holds it equal to
// docs/openapi.yaml's paths).
std::span<const HttpRoute> HttpFacadeRoutes();

// Thread-safe once started. The service must outlive it.
class HttpFacade {
 public:
  struct Options {
    int threads = 32;                          // connections served at once (keep-alive holds one)
    size_t max_body_bytes = 256u << 20;        // any request (a CSV upload is the largest)
    size_t max_localize_body_bytes = 1u << 20; // a localize request
    int read_timeout_seconds = 30;             // a stalled upload
    int write_timeout_seconds = 30;
    int idle_timeout_seconds = 10;             // keep-alive wait for the next request
    const TlsConfig* tls = nullptr;            // set: HTTPS with this material
  };
  // The body of GET /metrics.
  using MetricsFn = std::function<std::string()>;

  // Errors: INVALID_ARGUMENT when the TLS material is refused by httplib.
  static StatusOr<std::unique_ptr<HttpFacade>> Create(LocalizerService* service, MetricsFn metrics,
                                                      const Options& options);
  ~HttpFacade();  // Stop()

  // Binds `host`:`port` (0 picks a free port) and returns the bound port.
  // Errors: UNAVAILABLE naming the address when it cannot be bound.
  StatusOr<int> Bind(const std::string& host, int port);
  // Serves on a thread of its own until Stop().
  void Start();
  // Stops accepting, finishes the requests being handled, joins the threads. Idempotent.
  void Stop();

  struct Impl;  // holds the httplib server; defined in http_facade.cc

 private:
  explicit HttpFacade(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
};

}  // namespace fabloc::server
