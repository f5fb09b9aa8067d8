// HttpFacade: routes, JSON <-> proto translation and the wait for asynchronous answers.
#include "server/http_facade.h"

// Debian's libcpp-httplib.so is built with OpenSSL; every includer must agree on the class layouts.
#ifndef CPPHTTPLIB_OPENSSL_SUPPORT
#define CPPHTTPLIB_OPENSSL_SUPPORT
#endif
#include <google/protobuf/util/json_util.h>
#include <httplib.h>
#include <spdlog/spdlog.h>

#include <arpa/inet.h>
#include <dirent.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <mutex>
#include <thread>
#include <string_view>
#include <vector>
#include <nlohmann/json.hpp>
#include <utility>

#include "core/csv_dataset.h"
#include "server/error_reason.h"
#include "server/http_status.h"

namespace fabloc::server {
namespace {

constexpr const char* kJson = "application/json";
constexpr const char* kSitePattern = "([^/:]+)";

// An answer that arrives on another thread; the httplib thread waits for it.
class PendingStatus {
 public:
  LocalizerService::Done Callback(std::shared_ptr<PendingStatus> self) {
    return [self](const Status& s) {
      std::lock_guard<std::mutex> lock(self->mu_);
      self->status_ = s;
      self->done_ = true;
      self->cv_.notify_all();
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

std::string ToJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.always_print_primitive_fields = true;
  std::string out;
  // Printing a valid message cannot fail; an empty object is the safe answer if it ever did.
  if (!google::protobuf::util::MessageToJsonString(message, &out, options).ok()) out = "{}";
  return out;
}

Status FromJson(const std::string& body, const char* what, google::protobuf::Message* message) {
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  auto s = google::protobuf::util::JsonStringToMessage(body.empty() ? "{}" : body, message, options);
  if (!s.ok()) {
    return Status::InvalidArgument(std::string("request body: not a valid ") + what +
                                   " JSON object: " + std::string(s.message()));
  }
  return Status::Ok();
}

void Reply(httplib::Response& res, const Status& status, const google::protobuf::Message* message) {
  if (status.ok()) {
    res.status = 200;
    res.set_content(message != nullptr ? ToJson(*message) : "{}", kJson);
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

// The body's site must be empty or the path's.
Status CheckBodySite(const std::string& body_site, const std::string& path_site, const char* field) {
  if (body_site.empty() || body_site == path_site) return Status::Ok();
  return Status::InvalidArgument(std::string(field) + ": '" + body_site.substr(0, 64) +
                                 "' differs from the site in the path, '" + path_site.substr(0, 64) +
                                 "'");
}

// TrainOptions fields given as query parameters (?pzge=0.3&seed=7), by proto or JSON name.
Status TrainOptionsFromQuery(const httplib::Params& params, v1::TrainOptions* options) {
  const google::protobuf::Descriptor* descriptor = v1::TrainOptions::descriptor();
  for (const auto& [key, value] : params) {
    const google::protobuf::FieldDescriptor* field = descriptor->FindFieldByName(key);
    if (field == nullptr) field = descriptor->FindFieldByCamelcaseName(key);
    if (field == nullptr) {
      return Status::InvalidArgument("query parameter '" + key.substr(0, 64) +
                                     "': not a training option (see TrainOptions)");
    }
    nlohmann::json one = nlohmann::json::object();
    if (field->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_BOOL) {
      if (value != "true" && value != "false" && value != "1" && value != "0") {
        return Status::InvalidArgument("query parameter '" + key + "': '" + value.substr(0, 64) +
                                       "' is not a boolean (true or false)");
      }
      one[field->json_name()] = value == "true" || value == "1";
    } else {
      one[field->json_name()] = value;  // proto3 JSON takes numbers as strings too
    }
    v1::TrainOptions parsed;
    google::protobuf::util::JsonParseOptions parse_options;
    auto s = google::protobuf::util::JsonStringToMessage(
        one.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), &parsed, parse_options);
    if (!s.ok()) {
      return Status::InvalidArgument("query parameter '" + key + "': '" + value.substr(0, 64) +
                                     "' is not a valid " + std::string(field->type_name()));
    }
    options->MergeFrom(parsed);
  }
  return Status::Ok();
}

// The TrainingInput of a POST /v1/sites/{site}:train.
Status TrainingInputOf(const httplib::Request& req, const std::string& site, TrainingInput* input) {
  const std::string content_type = req.get_header_value("Content-Type");
  if (content_type.rfind("text/csv", 0) == 0) {
    v1::TrainOptions options;
    FABLOC_RETURN_IF_ERROR(TrainOptionsFromQuery(req.params, &options));
    FABLOC_RETURN_IF_ERROR(input->SetHeader(site, options));
    StatusOr<std::vector<LabelledScan>> scans = ParseUjiCsv(req.body, "request body (CSV)");
    if (!scans.ok()) return scans.status();
    return input->AddScans(std::move(*scans));
  }
  // A TrainBody {site, options, scans}, or the whole stream as one TrainRequest {header, scans}.
  const bool stream_shaped = req.body.find("\"header\"") != std::string::npos;
  v1::TrainBody body;
  v1::TrainRequest stream;
  Status parsed = stream_shaped ? FromJson(req.body, "TrainRequest", &stream)
                                : FromJson(req.body, "TrainBody", &body);
  if (!parsed.ok()) {
    Status other = stream_shaped ? FromJson(req.body, "TrainBody", &body)
                                 : FromJson(req.body, "TrainRequest", &stream);
    if (!other.ok()) return parsed;
    // The first parse may have half-filled its message; only the second one counts.
    if (stream_shaped) {
      stream.Clear();
    } else {
      body.Clear();
    }
  }
  const bool is_stream = stream.has_header() || stream.scans_size() > 0;
  v1::TrainOptions options = is_stream ? stream.header().options() : body.options();
  FABLOC_RETURN_IF_ERROR(TrainOptionsFromQuery(req.params, &options));
  FABLOC_RETURN_IF_ERROR(is_stream ? CheckBodySite(stream.header().site(), site, "header.site")
                                   : CheckBodySite(body.site(), site, "site"));
  FABLOC_RETURN_IF_ERROR(input->SetHeader(site, options));
  return input->AddScans(is_stream ? stream.scans() : body.scans());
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
  void Train(const httplib::Request& req, httplib::Response& res);
  void ListSites(const httplib::Request& req, httplib::Response& res);
  void GetSite(const httplib::Request& req, httplib::Response& res);
  void DeleteSite(const httplib::Request& req, httplib::Response& res);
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
    {{"POST", "/v1/sites/{site}:train"}, &HttpFacade::Impl::Train},
    {{"GET", "/v1/sites"}, &HttpFacade::Impl::ListSites},
    {{"GET", "/v1/sites/{site}"}, &HttpFacade::Impl::GetSite},
    {{"DELETE", "/v1/sites/{site}"}, &HttpFacade::Impl::DeleteSite},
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
  const std::string site = req.matches[1];
  v1::LocalizeRequest request;
  v1::LocalizeResponse response;
  bool reached_service = false;
  Status s = [&]() -> Status {
    if (req.body.size() > options.max_localize_body_bytes) {
      return Status::InvalidArgument("request body: " + std::to_string(req.body.size()) +
                                     " bytes; a localize request may have at most " +
                                     std::to_string(options.max_localize_body_bytes));
    }
    FABLOC_RETURN_IF_ERROR(FromJson(req.body, "LocalizeRequest", &request));
    FABLOC_RETURN_IF_ERROR(CheckBodySite(request.site(), site, "site"));
    request.set_site(site);
    reached_service = true;
    return WaitFor([&](LocalizerService::Done done) {
      service->Localize(ctx, &request, &response, std::move(done));
    });
  }();
  if (!reached_service) service->RecordRefused(ctx, "Localize", s);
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
    FABLOC_RETURN_IF_ERROR(TrainingInputOf(req, site, &input));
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
