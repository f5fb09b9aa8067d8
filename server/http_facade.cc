// HttpFacade: routes, replies and the wait for answers (decoding: server/http_request_decoding).
#include "server/http_facade.h"

// Debian's libcpp-httplib.so is built with OpenSSL; every includer must agree on the class layouts.
#ifndef CPPHTTPLIB_OPENSSL_SUPPORT
#define CPPHTTPLIB_OPENSSL_SUPPORT
#endif
#include <httplib.h>
#include <spdlog/spdlog.h>

#include <arpa/inet.h>
#include <dirent.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <atomic>
#include <charconv>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <mutex>
#include <thread>
#include <string_view>
#include <vector>
#include <nlohmann/json.hpp>
#include <utility>

#include "server/dashboard_assets.h"
#include "server/error_reason.h"
#include "server/http_request_decoding.h"
#include "server/http_status.h"
#include "server/localize_scan_json.h"
#include "server/proto_json.h"

namespace fabloc::server {
namespace {

constexpr const char* kJson = "application/json";
constexpr const char* kSitePattern = "([^/:]+)";

// An answer that arrives on another thread; the httplib thread waits for it. The answering thread
// wakes the waiter after releasing the lock (the callback's shared_ptr keeps this alive): woken
// under the lock, the waiter would block again on it at once, a second sleep and wake per request.
class PendingStatus {
 public:
  LocalizerService::Done Callback(std::shared_ptr<PendingStatus> self) {
    return [self](const Status& s) {
      {
        std::lock_guard<std::mutex> lock(self->mu_);
        self->status_ = s;
        self->done_ = true;
      }
      self->cv_.notify_one();
    };
  }
  Status Wait() {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [this] { return done_; });
    return status_;
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  bool done_ = false;
  Status status_;
};

Status WaitFor(const std::function<void(LocalizerService::Done)>& start) {
  auto pending = std::make_shared<PendingStatus>();
  start(pending->Callback(pending));
  return pending->Wait();
}

void Reply(httplib::Response& res, const Status& status, const google::protobuf::Message* message) {
  if (status.ok()) {
    res.status = 200;
    // Printed straight into the response body: no second copy of the answer.
    res.body.clear();
    if (message != nullptr) {
      AppendProtoJson(*message, &res.body);
    } else {
      res.body = "{}";
    }
    res.set_header("Content-Type", kJson);
    return;
  }
  res.status = HttpStatusCode(status.code());
  if (int retry = RetryAfterSeconds(status.code()); retry > 0) {
    res.set_header("Retry-After", std::to_string(retry));
  }
  res.set_content(ErrorJson(status), kJson);
}

RequestContext ContextOf(const httplib::Request& req, httplib::Response& res) {
  RequestContext ctx;
  ctx.protocol = "http";
  ctx.request_id = RequestIdOrNew(req.get_header_value("X-Request-Id"));
  ctx.authorization = req.get_header_value("Authorization");
  res.set_header("X-Request-Id", ctx.request_id);
  return ctx;
}

// The queue headers of a Train answer: X-Train-Queue-Position, the trainings ahead of it when it
// was admitted, and X-Train-Queue-Wait-Ms, how long it waited for its slot.
class TrainQueueHeaders {
 public:
  TrainObserver Observer(std::shared_ptr<TrainQueueHeaders> self) {
    TrainObserver observer;
    observer.queued = [self](int ahead) { self->ahead_.store(ahead); };
    observer.started = [self](std::chrono::milliseconds waited) {
      self->waited_ms_.store(waited.count());
    };
    return observer;
  }
  void Write(httplib::Response& res) const {
    if (const int ahead = ahead_.load(); ahead >= 0) {
      res.set_header("X-Train-Queue-Position", std::to_string(ahead));
    }
    if (const int64_t waited = waited_ms_.load(); waited >= 0) {
      res.set_header("X-Train-Queue-Wait-Ms", std::to_string(waited));
    }
  }

 private:
  std::atomic<int> ahead_{-1};
  std::atomic<int64_t> waited_ms_{-1};
};

// An HTTP client's deadline for a Train: "X-Request-Timeout-Ms: <ms>" (HTTP has no deadline of its
// own; gRPC's grpc-timeout plays this part). A training still waiting for its slot then is refused
// with DEADLINE_EXCEEDED.
Status TrainDeadlineOf(const httplib::Request& req, RequestContext* ctx) {
  if (!req.has_header("X-Request-Timeout-Ms")) return Status::Ok();
  const std::string text = req.get_header_value("X-Request-Timeout-Ms");
  char* end = nullptr;
  const long long ms = std::strtoll(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || ms <= 0) {
    return Status::InvalidArgument("header X-Request-Timeout-Ms: '" + text.substr(0, 32) +
                                   "' is not a positive number of milliseconds");
  }
  ctx->deadline = ctx->start + std::chrono::milliseconds(ms);
  return Status::Ok();
}

// The local port of socket `fd`, or 0 when it is not a connected TCP socket.
int ConnectedLocalPort(int fd) {
  sockaddr_storage local{};
  sockaddr_storage peer{};
  socklen_t local_len = sizeof local;
  socklen_t peer_len = sizeof peer;
  if (getsockname(fd, reinterpret_cast<sockaddr*>(&local), &local_len) != 0) return 0;
  if (getpeername(fd, reinterpret_cast<sockaddr*>(&peer), &peer_len) != 0) return 0;
  if (local.ss_family == AF_INET) return ntohs(reinterpret_cast<sockaddr_in*>(&local)->sin_port);
  if (local.ss_family == AF_INET6) return ntohs(reinterpret_cast<sockaddr_in6*>(&local)->sin6_port);
  return 0;
}

// httplib keeps an idle keep-alive connection until its timeout even after stop(). Shutting down
// the read side of every connection accepted on `port` ends those waits at once; a response being
// written still goes out.
void EndIdleConnections(int port) {
  DIR* dir = opendir("/proc/self/fd");
  if (dir == nullptr) return;
  while (dirent* entry = readdir(dir)) {
    const int fd = std::atoi(entry->d_name);
    if (fd > 2 && fd != dirfd(dir) && ConnectedLocalPort(fd) == port) ::shutdown(fd, SHUT_RD);
  }
  closedir(dir);
}

}  // namespace

struct HttpFacade::Impl {
  LocalizerService* service = nullptr;
  MetricsFn metrics;
  Options options;
  std::unique_ptr<httplib::Server> http;
  int port = 0;
  // Requests between their headers and their answer (pre- to post-routing); Stop waits for them.
  std::atomic<int> in_flight{0};

  void Routes();
  void Localize(const httplib::Request& req, httplib::Response& res);
  void LocalizeBatch(const httplib::Request& req, httplib::Response& res);
  void Train(const httplib::Request& req, httplib::Response& res);
  void ListSites(const httplib::Request& req, httplib::Response& res);
  void GetSite(const httplib::Request& req, httplib::Response& res);
  void DeleteSite(const httplib::Request& req, httplib::Response& res);
  void ListPlaces(const httplib::Request& req, httplib::Response& res);
  void Dashboard(const httplib::Request& req, httplib::Response& res);
  void Healthz(const httplib::Request& req, httplib::Response& res);
  void Ready(const httplib::Request& req, httplib::Response& res);
  void Metrics(const httplib::Request& req, httplib::Response& res);
};

namespace {

struct RouteHandler {
  HttpRoute route;
  void (HttpFacade::Impl::*handle)(const httplib::Request&, httplib::Response&);
};

// The one list of routes: Routes() registers these and HttpFacadeRoutes() reports them.
constexpr RouteHandler kRouteHandlers[] = {
    {{"POST", "/v1/sites/{site}:localize"}, &HttpFacade::Impl::Localize},
    {{"POST", "/v1/sites/{site}:localizeBatch"}, &HttpFacade::Impl::LocalizeBatch},
    {{"POST", "/v1/sites/{site}:train"}, &HttpFacade::Impl::Train},
    {{"GET", "/v1/sites"}, &HttpFacade::Impl::ListSites},
    {{"GET", "/v1/sites/{site}"}, &HttpFacade::Impl::GetSite},
    {{"DELETE", "/v1/sites/{site}"}, &HttpFacade::Impl::DeleteSite},
    {{"GET", "/v1/sites/{site}/places"}, &HttpFacade::Impl::ListPlaces},
    // The dashboard's compiled-in assets (server/dashboard_assets.h), one route each.
    {{"GET", "/"}, &HttpFacade::Impl::Dashboard},
    {{"GET", "/dashboard/app.js"}, &HttpFacade::Impl::Dashboard},
    {{"GET", "/dashboard/replay.js"}, &HttpFacade::Impl::Dashboard},
    {{"GET", "/dashboard/style.css"}, &HttpFacade::Impl::Dashboard},
    {{"GET", "/healthz"}, &HttpFacade::Impl::Healthz},
    {{"GET", "/readyz"}, &HttpFacade::Impl::Ready},
    {{"GET", "/metrics"}, &HttpFacade::Impl::Metrics},
};

// "/v1/sites/{site}:train" -> the regex httplib matches, the site captured as matches[1].
std::string PathPattern(std::string_view path) {
  std::string pattern(path);
  if (size_t at = pattern.find("{site}"); at != std::string::npos) {
    pattern.replace(at, 6, kSitePattern);
  }
  return pattern;
}

}  // namespace

std::span<const HttpRoute> HttpFacadeRoutes() {
  static const std::vector<HttpRoute> routes = [] {
    std::vector<HttpRoute> out;
    for (const RouteHandler& handler : kRouteHandlers) out.push_back(handler.route);
    return out;
  }();
  return routes;
}

void HttpFacade::Impl::Localize(const httplib::Request& req, httplib::Response& res) {
  RequestContext ctx = ContextOf(req, res);
  // This thread waits for its answer, so one request and response per thread can be reused: their
  // strings and readings keep their memory from one request to the next.
  thread_local LocalizeScan scan;
  thread_local v1::LocalizeRequest request;
  thread_local v1::LocalizeResponse response;
  response.Clear();
  bool reached_service = false;
  const bool too_large = req.body.size() > options.max_localize_body_bytes;
  Status s = [&]() -> Status {
    if (too_large) {
      return Status::InvalidArgument("request body: " + std::to_string(req.body.size()) +
                                     " bytes; a localize request may have at most " +
                                     std::to_string(options.max_localize_body_bytes));
    }
    const std::string_view site(req.matches[1].first, req.matches[1].second);
    // The common body goes straight into the engine's scan; any other one (or a refused one) is
    // read by the general decoder, which also words its errors.
    if (DecodeLocalizeScan(req.body, site, &scan)) {
      reached_service = true;
      return WaitFor([&](LocalizerService::Done done) {
        service->Localize(ctx, &scan, &response, std::move(done));
      });
    }
    request.Clear();
    FABLOC_RETURN_IF_ERROR(DecodeLocalizeRequest(req.body, site, &request));
    reached_service = true;
    return WaitFor([&](LocalizerService::Done done) {
      service->Localize(ctx, &request, &response, std::move(done));
    });
  }();
  if (!reached_service) service->RecordRefused(ctx, "Localize", s);
  Reply(res, s, &response);
  if (too_large) res.status = 413;  // Payload Too Large, as for a body over --max-body-bytes
}

void HttpFacade::Impl::LocalizeBatch(const httplib::Request& req, httplib::Response& res) {
  RequestContext ctx = ContextOf(req, res);
  const std::string site = req.matches[1];
  v1::LocalizeBatchRequest request;
  v1::LocalizeBatchResponse response;
  bool reached_service = false;
  Status s = [&]() -> Status {
    FABLOC_RETURN_IF_ERROR(DecodeLocalizeBatchRequest(req.body, site, &request));
    reached_service = true;
    return WaitFor([&](LocalizerService::Done done) {
      service->LocalizeBatch(ctx, &request, &response, std::move(done));
    });
  }();
  if (!reached_service) service->RecordRefused(ctx, "LocalizeBatch", s);
  Reply(res, s, &response);
}

void HttpFacade::Impl::Train(const httplib::Request& req, httplib::Response& res) {
  RequestContext ctx = ContextOf(req, res);
  const std::string site = req.matches[1];
  v1::TrainResponse response;
  bool reached_service = false;
  // Where the training stood: set on the pool thread before the answer, read after it.
  auto queue = std::make_shared<TrainQueueHeaders>();
  Status s = [&]() -> Status {
    // The one authorization of the call, before any time is spent on a large body.
    StatusOr<TrainGrant> grant = service->AuthorizeTrain(ctx, site);
    if (!grant.ok()) return grant.status();
    FABLOC_RETURN_IF_ERROR(TrainDeadlineOf(req, &ctx));
    TrainingInput input;
    FABLOC_RETURN_IF_ERROR(DecodeTrainingInput(req.body, req.get_header_value("Content-Type"),
                                               req.params, site, &input));
    reached_service = true;
    return WaitFor([&](LocalizerService::Done done) {
      service->Train(ctx, *grant, std::move(input), &response, std::move(done),
                     queue->Observer(queue));
    });
  }();
  if (!reached_service) service->RecordRefused(ctx, "Train", s);
  queue->Write(res);
  Reply(res, s, &response);
}

void HttpFacade::Impl::ListSites(const httplib::Request& req, httplib::Response& res) {
  RequestContext ctx = ContextOf(req, res);
  v1::ListSitesResponse response;
  Reply(res, service->ListSites(ctx, v1::ListSitesRequest(), &response), &response);
}

void HttpFacade::Impl::GetSite(const httplib::Request& req, httplib::Response& res) {
  RequestContext ctx = ContextOf(req, res);
  v1::GetSiteRequest request;
  request.set_site(req.matches[1]);
  v1::Site response;
  Reply(res, service->GetSite(ctx, request, &response), &response);
}

void HttpFacade::Impl::DeleteSite(const httplib::Request& req, httplib::Response& res) {
  RequestContext ctx = ContextOf(req, res);
  v1::DeleteSiteRequest request;
  request.set_site(req.matches[1]);
  v1::DeleteSiteResponse response;
  Reply(res, service->DeleteSite(ctx, request, &response), &response);
}

// ListPlaces' query parameters: pageSize / page_size and pageToken / page_token.
Status ListPlacesRequestFromQuery(const httplib::Params& params, v1::ListPlacesRequest* request) {
  for (const auto& [key, value] : params) {
    if (key == "pageSize" || key == "page_size") {
      int size = 0;
      auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), size);
      if (value.empty() || ec != std::errc() || end != value.data() + value.size()) {
        return Status::InvalidArgument("query parameter '" + key + "': '" + value.substr(0, 64) +
                                       "' is not an integer page size");
      }
      request->set_page_size(size);
    } else if (key == "pageToken" || key == "page_token") {
      request->set_page_token(value);
    } else {
      return Status::InvalidArgument("query parameter '" + key.substr(0, 64) +
                                     "': not a ListPlaces parameter (pageSize, pageToken)");
    }
  }
  return Status::Ok();
}

void HttpFacade::Impl::ListPlaces(const httplib::Request& req, httplib::Response& res) {
  RequestContext ctx = ContextOf(req, res);
  v1::ListPlacesRequest request;
  request.set_site(req.matches[1]);
  v1::ListPlacesResponse response;
  Status parsed = ListPlacesRequestFromQuery(req.params, &request);
  if (!parsed.ok()) {
    service->RecordRefused(ctx, "ListPlaces", parsed);
    Reply(res, parsed, nullptr);
    return;
  }
  Reply(res, service->ListPlaces(ctx, request, &response), &response);
}

void HttpFacade::Impl::Dashboard(const httplib::Request& req, httplib::Response& res) {
  const DashboardAsset* asset = FindDashboardAsset(req.path);
  if (asset == nullptr) {
    res.status = 404;
    res.set_content(ErrorJson(Status::NotFound("no dashboard asset " + req.path.substr(0, 200))), kJson);
    return;
  }
  // The page may load only its own assets and call only this server's API.
  res.set_header("Content-Security-Policy",
                 "default-src 'none'; script-src 'self'; style-src 'self'; connect-src 'self'; "
                 "img-src 'self' data:; base-uri 'none'; form-action 'none'; frame-ancestors 'none'");
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_header("Referrer-Policy", "no-referrer");
  res.set_header("Cache-Control", "no-cache");
  res.set_content(std::string(asset->body), std::string(asset->content_type).c_str());
}

void HttpFacade::Impl::Healthz(const httplib::Request&, httplib::Response& res) {
  res.set_content("{\"status\":\"ok\"}", kJson);
}

void HttpFacade::Impl::Metrics(const httplib::Request&, httplib::Response& res) {
  res.set_content(metrics(), "text/plain; version=0.0.4; charset=utf-8");
}

void HttpFacade::Impl::Ready(const httplib::Request&, httplib::Response& res) {
  nlohmann::json sites = nlohmann::json::array();
  const Readiness readiness = service->CheckReadiness();
  const bool ready = readiness.ready;
  for (const SiteSnapshot& snap : readiness.sites) {
    nlohmann::json site = {{"name", snap.name}, {"state", SiteStateName(snap.state)}};
    if (snap.served) site["modelVersion"] = snap.served->version;
    if (snap.retraining) site["retraining"] = true;
    if (!snap.error.empty()) site["error"] = snap.error;
    sites.push_back(std::move(site));
  }
  nlohmann::json body = {{"ready", ready}, {"sites", std::move(sites)}};
  res.status = ready ? 200 : 503;
  res.set_content(body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), kJson);
}

void HttpFacade::Impl::Routes() {
  for (const RouteHandler& handler : kRouteHandlers) {
    const std::string method = handler.route.method;
    const std::string pattern = PathPattern(handler.route.path);
    auto handle = [this, member = handler.handle](const httplib::Request& req,
                                                  httplib::Response& res) { (this->*member)(req, res); };
    if (method == "GET") {
      http->Get(pattern, handle);
    } else if (method == "POST") {
      http->Post(pattern, handle);
    } else {
      http->Delete(pattern, handle);
    }
  }

  // httplib's own refusals (no route, body too large, malformed request) get the JSON error body.
  http->set_error_handler([this](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;
    StatusCode code = StatusCode::kInvalidArgument;
    std::string message;
    std::string finer_reason;
    if (res.status == 404) {
      code = StatusCode::kNotFound;
      finer_reason = reason::kRouteNotFound;
      message = "no route for " + req.method + " " + req.path.substr(0, 200);
    } else if (res.status == 413) {
      message = "request body larger than the limit of " + std::to_string(options.max_body_bytes) +
                " bytes (--max-body-bytes)";
    } else if (res.status == 400) {
      // httplib refuses these before any route sees them.
      message = "malformed HTTP request for " + req.method + " " + req.path.substr(0, 200) +
                " (bad request line or header, or a header line over 8 KiB)";
    } else {
      message = "HTTP " + std::to_string(res.status) + " for " + req.method + " " +
                req.path.substr(0, 200);
      if (res.status >= 500) code = StatusCode::kInternal;
    }
    res.set_content(ErrorJson(Status(code, message).WithReason(finer_reason)), kJson);
  });
  http->set_exception_handler(
      [](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
        std::string what = "unknown exception";
        try {
          if (ep) std::rethrow_exception(ep);
        } catch (const std::exception& e) {
          what = e.what();
        } catch (...) {
        }
        spdlog::error("http {} {}: handler failed: {}", req.method, req.path.substr(0, 200), what);
        res.status = 500;
        res.set_content(ErrorJson(Status::Internal("internal error handling " + req.method + " " +
                                                   req.path.substr(0, 200))),
                        kJson);
      });
  // A request is routed and answered on one httplib thread; the flag pairs each answer with its
  // routing (httplib's own early refusals are answered without being routed).
  static thread_local bool routed = false;
  http->set_pre_routing_handler([this](const httplib::Request&, httplib::Response&) {
    // Still set: the previous request on this thread lost its client mid-body; this one inherits
    // its count.
    if (!routed) in_flight.fetch_add(1);
    routed = true;
    return httplib::Server::HandlerResponse::Unhandled;
  });
  // Every answer echoes the request id, including httplib's own refusals.
  http->set_post_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    if (routed) in_flight.fetch_sub(1);
    routed = false;
    if (!res.has_header("X-Request-Id")) {
      res.set_header("X-Request-Id", RequestIdOrNew(req.get_header_value("X-Request-Id")));
    }
  });
}

HttpFacade::HttpFacade(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

HttpFacade::~HttpFacade() { Stop(); }

StatusOr<std::unique_ptr<HttpFacade>> HttpFacade::Create(LocalizerService* service,
                                                         MetricsFn metrics, const Options& options) {
  auto impl = std::make_unique<Impl>();
  impl->service = service;
  impl->metrics = std::move(metrics);
  impl->options = options;
  if (options.tls != nullptr) {
    const TlsConfig& tls = *options.tls;
    auto ssl = std::make_unique<httplib::SSLServer>(
        tls.cert_file().c_str(), tls.key_file().c_str(),
        tls.mutual() ? tls.client_ca_file().c_str() : nullptr);
    if (!ssl->is_valid()) {
      return Status::InvalidArgument("HTTPS: the TLS certificate " + tls.cert_file() + " / key " +
                                     tls.key_file() + " were refused by the HTTP server");
    }
    impl->http = std::move(ssl);
  } else {
    impl->http = std::make_unique<httplib::Server>();
  }
  httplib::Server& http = *impl->http;
  const int threads = std::max(1, options.threads);
  http.new_task_queue = [threads] { return new httplib::ThreadPool(static_cast<size_t>(threads)); };
  http.set_payload_max_length(options.max_body_bytes);
  http.set_read_timeout(options.read_timeout_seconds, 0);
  http.set_write_timeout(options.write_timeout_seconds, 0);
  http.set_keep_alive_timeout(options.idle_timeout_seconds);
  http.set_keep_alive_max_count(100000);
  // httplib's default is SO_REUSEPORT, which lets a second server bind a port already in use and
  // silently share its traffic; SO_REUSEADDR alone still allows a quick restart on the same port.
  http.set_socket_options([](int sock) {
    int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  // Headers and body go out in separate writes; without this, Nagle holds the body back until the
  // client's delayed ACK of the headers (~40 ms per keep-alive request).
  http.set_tcp_nodelay(true);
  impl->Routes();
  return std::unique_ptr<HttpFacade>(new HttpFacade(std::move(impl)));
}

StatusOr<int> HttpFacade::Bind(const std::string& host, int port) {
  int bound = port;
  if (port == 0) {
    bound = impl_->http->bind_to_any_port(host);
  } else if (!impl_->http->bind_to_port(host, port)) {
    bound = -1;
  }
  if (bound <= 0) {
    return Status::Unavailable("--http-addr " + host + ":" + std::to_string(port) +
                               ": cannot listen (address in use or not local?)");
  }
  impl_->port = bound;
  return bound;
}

void HttpFacade::Start() {
  thread_ = std::thread([this] {
    if (!impl_->http->listen_after_bind()) spdlog::error("HTTP server stopped listening unexpectedly");
  });
}

void HttpFacade::Stop() {
  if (!thread_.joinable()) return;
  impl_->http->stop();
  // Requests in flight finish (their handlers wait for the pools); a request that never reaches
  // post-routing (its client vanished mid-body) must not hold shutdown for ever.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (impl_->in_flight.load() > 0 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EndIdleConnections(impl_->port);
  thread_.join();
}

}  // namespace fabloc::server
