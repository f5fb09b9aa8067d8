// One raw HTTP(S) request for tests that must see exactly what the server answers: status code,
// headers and body, including refusals a typed client would hide. Parses the {"error": {"code",
// "message"}} body when there is one.
#pragma once

// Debian's cpp-httplib is a compiled library built with OpenSSL; every includer must agree.
#ifndef CPPHTTPLIB_OPENSSL_SUPPORT
#define CPPHTTPLIB_OPENSSL_SUPPORT
#endif
#include <httplib.h>

#include <signal.h>

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>

namespace fabloc::testing {

struct HttpCallOptions {
  std::string authorization;  // the Authorization header, when set ("Bearer t")
  std::string content_type = "application/json";
  int timeout_seconds = 60;
  // HTTPS (base starting with "https://"): the CA that signs the server, and an optional client
  // certificate for mutual TLS.
  std::string ca_file;
  std::string client_cert_file;
  std::string client_key_file;
};

struct HttpAnswer {
  int status = 0;               // 0: no answer (connection refused, reset, TLS failure)
  std::string transport_error;  // set when status is 0
  std::string body;
  httplib::Headers headers;
  std::string error_code;       // error.code of a JSON error body
  std::string error_message;    // error.message
  bool error_body = false;      // the body was {"error": {"code": string, "message": string}}
};

inline std::ostream& operator<<(std::ostream& os, const HttpAnswer& a) {
  if (a.status == 0) return os << "no answer (" << a.transport_error << ")";
  return os << a.status << " " << a.body.substr(0, 600);
}

// `method` is GET, POST or DELETE; `base` is "http://host:port" or "https://host:port".
inline HttpAnswer HttpCall(const std::string& base, const std::string& method,
                           const std::string& path, const std::string& body = "",
                           const HttpCallOptions& options = {}) {
  // A server that hangs up on a TLS client (refused certificate) must fail the call, not kill the
  // test binary: OpenSSL writes without MSG_NOSIGNAL.
  static const bool sigpipe_ignored = signal(SIGPIPE, SIG_IGN) != SIG_ERR;
  (void)sigpipe_ignored;
  std::unique_ptr<httplib::Client> client;
  if (options.client_cert_file.empty()) {
    client = std::make_unique<httplib::Client>(base);
  } else {
    client = std::make_unique<httplib::Client>(base, options.client_cert_file,
                                               options.client_key_file);
  }
  if (!options.ca_file.empty()) client->set_ca_cert_path(options.ca_file.c_str());
  client->enable_server_certificate_verification(true);
  client->set_connection_timeout(options.timeout_seconds, 0);
  client->set_read_timeout(options.timeout_seconds, 0);
  client->set_write_timeout(options.timeout_seconds, 0);
  httplib::Headers headers;
  if (!options.authorization.empty()) headers.emplace("Authorization", options.authorization);
  httplib::Result result = method == "GET"      ? client->Get(path, headers)
                           : method == "DELETE" ? client->Delete(path, headers)
                                                : client->Post(path, headers, body, options.content_type);
  HttpAnswer answer;
  if (!result) {
    answer.transport_error = httplib::to_string(result.error());
    return answer;
  }
  answer.status = result->status;
  answer.body = result->body;
  answer.headers = result->headers;
  const nlohmann::json json = nlohmann::json::parse(answer.body, nullptr, false);
  if (json.is_object() && json.contains("error") && json["error"].is_object()) {
    const nlohmann::json& error = json["error"];
    if (error.contains("code") && error["code"].is_string() && error.contains("message") &&
        error["message"].is_string()) {
      answer.error_body = true;
      answer.error_code = error["code"].get<std::string>();
      answer.error_message = error["message"].get<std::string>();
    }
  }
  return answer;
}

}  // namespace fabloc::testing
