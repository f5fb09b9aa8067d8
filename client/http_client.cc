// HttpClient: proto JSON over httplib, one keep-alive connection per client.
#include "client/http_client.h"

#include <cctype>

#include <google/protobuf/util/json_util.h>
#include <httplib.h>

#include "client/proto_convert.h"
#include "client/remote_status.h"

namespace fabloc::client {

namespace {

using google::protobuf::util::JsonParseOptions;
using google::protobuf::util::JsonPrintOptions;

struct ParsedAddress {
  bool tls = false;
  std::string host;
  int port = 0;
};

StatusOr<ParsedAddress> ParseAddress(const std::string& address, bool tls) {
  ParsedAddress out;
  out.tls = tls;
  std::string rest = address;
  if (rest.rfind("https://", 0) == 0) {
    out.tls = true;
    rest = rest.substr(8);
  } else if (rest.rfind("http://", 0) == 0) {
    rest = rest.substr(7);
  }
  while (!rest.empty() && rest.back() == '/') rest.pop_back();
  const size_t colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size()) {
    return Status::InvalidArgument("HTTP address '" + address + "': expected host:port");
  }
  const std::string port = rest.substr(colon + 1);
  for (char c : port) {
    if (!std::isdigit(static_cast<unsigned char>(c))) {
      return Status::InvalidArgument("HTTP address '" + address + "': port '" + port +
                                     "' is not a number");
    }
  }
  out.port = std::stoi(port);
  if (out.port <= 0 || out.port > 65535) {
    return Status::InvalidArgument("HTTP address '" + address + "': port out of range");
  }
  out.host = rest.substr(0, colon);
  if (out.host.size() > 2 && out.host.front() == '[' && out.host.back() == ']') {
    out.host = out.host.substr(1, out.host.size() - 2);
  }
  return out;
}

Status TransportError(httplib::Error error, const std::string& address) {
  std::string message = "HTTP server " + address + ": " + httplib::to_string(error);
  switch (error) {
    case httplib::Error::Read:
    case httplib::Error::ConnectionTimeout:
      return Status::DeadlineExceeded(std::move(message));
    case httplib::Error::SSLServerVerification:
    case httplib::Error::SSLLoadingCerts:
      return Status::Unavailable(std::move(message) + " (TLS certificate check failed)");
    default:
      return Status::Unavailable(std::move(message));
  }
}

template <typename Message>
StatusOr<Message> ParseJson(const std::string& body, const char* what) {
  Message message;
  JsonParseOptions options;
  options.ignore_unknown_fields = true;
  auto status = google::protobuf::util::JsonStringToMessage(body, &message, options);
  if (!status.ok()) {
    return Status::Internal(std::string("server's ") + what + " is not valid JSON for " +
                            Message::descriptor()->full_name() + ": " +
                            std::string(status.message()));
  }
  return message;
}

std::string ToJson(const google::protobuf::Message& message) {
  std::string out;
  JsonPrintOptions options;
  (void)google::protobuf::util::MessageToJsonString(message, &out, options);
  return out;
}

}  // namespace

std::string SitePath(const std::string& site) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string out = "/v1/sites/";
  for (unsigned char c : site) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~') {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

StatusOr<std::unique_ptr<HttpClient>> HttpClient::Create(const ClientOptions& options) {
  StatusOr<ParsedAddress> parsed = ParseAddress(options.address, options.tls);
  if (!parsed.ok()) return parsed.status();
  // With a server-name override the client connects by that name, mapped to the real host, so
  // the certificate is checked against it.
  const std::string name = options.tls_server_name.empty() ? parsed->host : options.tls_server_name;
  const std::string url =
      std::string(parsed->tls ? "https://" : "http://") + name + ":" + std::to_string(parsed->port);
  auto http = std::make_unique<httplib::Client>(url);
  if (!http->is_valid()) {
    return Status::InvalidArgument("HTTP address '" + options.address + "': not usable");
  }
  if (name != parsed->host) http->set_hostname_addr_map({{name, parsed->host}});
  if (parsed->tls) {
    if (!options.tls_ca_file.empty()) {
      std::FILE* f = std::fopen(options.tls_ca_file.c_str(), "rb");
      if (f == nullptr) {
        return Status::NotFound("TLS CA file " + options.tls_ca_file + ": cannot open file");
      }
      std::fclose(f);
      http->set_ca_cert_path(options.tls_ca_file);
    }
    http->enable_server_certificate_verification(true);
  }
  http->set_keep_alive(true);
  http->set_tcp_nodelay(true);
  http->set_connection_timeout(options.connect_timeout);
  http->set_write_timeout(options.timeout);
  if (!options.token.empty()) http->set_bearer_token_auth(options.token);
  ClientOptions stored = options;
  stored.tls = parsed->tls;
  return std::unique_ptr<HttpClient>(new HttpClient(std::move(stored), std::move(http)));
}

HttpClient::HttpClient(ClientOptions options, std::unique_ptr<httplib::Client> http)
    : options_(std::move(options)), http_(std::move(http)) {}

HttpClient::~HttpClient() = default;

StatusOr<std::string> HttpClient::Call(const char* method, const std::string& path,
                                       const std::string& body,
                                       std::chrono::milliseconds timeout) {
  std::lock_guard<std::mutex> lock(mu_);
  http_->set_read_timeout(timeout);
  const std::string method_name = method;
  httplib::Result result = method_name == "GET"      ? http_->Get(path)
                           : method_name == "DELETE" ? http_->Delete(path)
                                                     : http_->Post(path, body, "application/json");
  if (!result) return TransportError(result.error(), options_.address);
  if (result->status < 200 || result->status >= 300) {
    return FromHttpError(result->status, result->body);
  }
  return std::move(result->body);
}

StatusOr<fabloc::v1::LocalizeResponse> HttpClient::Localize(
    const fabloc::v1::LocalizeRequest& request) {
  StatusOr<std::string> body =
      Call("POST", SitePath(request.site()) + ":localize", ToJson(request), options_.timeout);
  if (!body.ok()) return body.status();
  return ParseJson<fabloc::v1::LocalizeResponse>(*body, "localize response");
}

StatusOr<fabloc::v1::LocalizeBatchResponse> HttpClient::LocalizeBatch(
    const fabloc::v1::LocalizeBatchRequest& request) {
  StatusOr<std::string> body =
      Call("POST", SitePath(request.site()) + ":localizeBatch", ToJson(request), options_.timeout);
  if (!body.ok()) return body.status();
  return ParseJson<fabloc::v1::LocalizeBatchResponse>(*body, "localizeBatch response");
}

Status HttpClient::LocalizeJson(const std::string& site, const std::string& json_body,
                                std::string* response_body) {
  return PostRawJson(SitePath(site) + ":localize", json_body, response_body);
}

Status HttpClient::LocalizeBatchJson(const std::string& site, const std::string& json_body,
                                     std::string* response_body) {
  return PostRawJson(SitePath(site) + ":localizeBatch", json_body, response_body);
}

Status HttpClient::PostRawJson(const std::string& path, const std::string& json_body,
                               std::string* response_body) {
  StatusOr<std::string> body = Call("POST", path, json_body, options_.timeout);
  if (!body.ok()) return body.status();
  *response_body = std::move(body).value();
  return Status::Ok();
}

StatusOr<fabloc::v1::TrainResponse> HttpClient::Train(const TrainCall& call,
                                                      const std::vector<LabelledScan>& scans) {
  fabloc::v1::TrainRequest request;
  request.mutable_header()->set_site(call.site);
  *request.mutable_header()->mutable_options() = call.options;
  request.mutable_scans()->Reserve(static_cast<int>(scans.size()));
  for (const LabelledScan& scan : scans) ToProto(scan, request.add_scans());
  if (call.progress) call.progress(0, scans.size());
  StatusOr<std::string> body =
      Call("POST", SitePath(call.site) + ":train", ToJson(request), options_.train_timeout);
  if (!body.ok()) return body.status();
  if (call.progress) call.progress(scans.size(), scans.size());
  return ParseJson<fabloc::v1::TrainResponse>(*body, "train response");
}

StatusOr<fabloc::v1::ListSitesResponse> HttpClient::ListSites() {
  StatusOr<std::string> body = Call("GET", "/v1/sites", "", options_.timeout);
  if (!body.ok()) return body.status();
  return ParseJson<fabloc::v1::ListSitesResponse>(*body, "site list");
}

StatusOr<fabloc::v1::Site> HttpClient::GetSite(const std::string& site) {
  StatusOr<std::string> body = Call("GET", SitePath(site), "", options_.timeout);
  if (!body.ok()) return body.status();
  return ParseJson<fabloc::v1::Site>(*body, "site");
}

Status HttpClient::DeleteSite(const std::string& site) {
  StatusOr<std::string> body = Call("DELETE", SitePath(site), "", options_.timeout);
  return body.ok() ? Status::Ok() : body.status();
}

StatusOr<std::pair<int, std::string>> HttpClient::Get(const std::string& path) {
  std::lock_guard<std::mutex> lock(mu_);
  http_->set_read_timeout(options_.timeout);
  httplib::Result result = http_->Get(path);
  if (!result) return TransportError(result.error(), options_.address);
  return std::make_pair(result->status, std::move(result->body));
}

}  // namespace fabloc::client
