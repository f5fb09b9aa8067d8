// Connection options, endpoint selection, exit codes and output helpers of the `fabloc` CLI.
#include "client/cli_context.h"

#include <cstdlib>
#include <iostream>

#include <CLI/CLI.hpp>
#include <google/protobuf/util/json_util.h>

namespace fabloc::cli {

namespace {

std::string Env(const char* name) {
  const char* value = std::getenv(name);
  return value == nullptr ? std::string() : std::string(value);
}

bool StripPrefix(std::string* text, const std::string& prefix) {
  if (text->rfind(prefix, 0) != 0) return false;
  *text = text->substr(prefix.size());
  return true;
}

}  // namespace

void AddGlobalOptions(CLI::App& app, GlobalOptions* options) {
  app.fallthrough();
  app.add_option("--server", options->server,
                 "Server address: http[s]://HOST:PORT for HTTP, [grpc://]HOST:PORT for gRPC "
                 "(default $FABLOC_SERVER, else 127.0.0.1:50051 over gRPC)");
  app.add_option("--http", options->http, "Talk HTTP/JSON to HOST:PORT");
  app.add_option("--grpc", options->grpc, "Talk gRPC to HOST:PORT");
  app.add_option("--token", options->token, "Bearer token (default $FABLOC_TOKEN)");
  app.add_option("--tls-ca", options->tls_ca,
                 "Use TLS, trusting the CA certificates in this PEM file (default $FABLOC_TLS_CA)");
  app.add_flag("--tls", options->tls, "Use TLS with the system's CA certificates");
  app.add_option("--tls-server-name", options->tls_server_name,
                 "Name to check in the server's certificate (default: the host of the address)");
  app.add_flag("--json", options->json, "Print machine-readable JSON on stdout");
  app.add_option("--timeout", options->timeout_seconds, "Seconds to wait for each call")
      ->check(CLI::PositiveNumber);
}

StatusOr<Endpoint> ResolveEndpoint(const GlobalOptions& options) {
  const int given = !options.server.empty() + !options.http.empty() + !options.grpc.empty();
  if (given > 1) {
    return Status::InvalidArgument("give at most one of --server, --http and --grpc");
  }
  Endpoint endpoint;
  std::string address;
  if (!options.http.empty()) {
    endpoint.protocol = client::Protocol::kHttp;
    address = options.http;
  } else if (!options.grpc.empty()) {
    endpoint.protocol = client::Protocol::kGrpc;
    address = options.grpc;
  } else {
    address = options.server.empty() ? Env("FABLOC_SERVER") : options.server;
    if (address.empty()) address = "127.0.0.1:50051";
    if (address.rfind("http://", 0) == 0 || address.rfind("https://", 0) == 0) {
      endpoint.protocol = client::Protocol::kHttp;
    } else {
      StripPrefix(&address, "grpc://");
      endpoint.protocol = client::Protocol::kGrpc;
    }
  }
  client::ClientOptions& out = endpoint.options;
  if (StripPrefix(&address, "grpcs://")) out.tls = true;
  out.address = address;
  out.token = options.token.empty() ? Env("FABLOC_TOKEN") : options.token;
  out.tls_ca_file = options.tls_ca.empty() ? Env("FABLOC_TLS_CA") : options.tls_ca;
  out.tls = out.tls || options.tls || !out.tls_ca_file.empty() || address.rfind("https://", 0) == 0;
  out.tls_server_name = options.tls_server_name;
  out.timeout = std::chrono::milliseconds(static_cast<int64_t>(options.timeout_seconds * 1000));
  if (out.address.empty()) return Status::InvalidArgument("server address is empty");
  return endpoint;
}

int Connect(const GlobalOptions& options, std::unique_ptr<client::Client>* out) {
  StatusOr<Endpoint> endpoint = ResolveEndpoint(options);
  if (!endpoint.ok()) return UsageError(endpoint.status().message());
  StatusOr<std::unique_ptr<client::Client>> made =
      client::NewClient(endpoint->protocol, endpoint->options);
  if (!made.ok()) return UsageError(made.status().message());
  *out = std::move(made).value();
  return kExitOk;
}

int ExitCodeFor(const Status& status) {
  switch (status.code()) {
    case StatusCode::kOk: return kExitOk;
    case StatusCode::kNotFound: return kExitNotFound;
    case StatusCode::kUnavailable:
    case StatusCode::kDeadlineExceeded: return kExitUnavailable;
    default: return kExitFailure;
  }
}

int Fail(const Status& status) {
  std::cerr << "fabloc: " << status.ToString() << "\n";
  return ExitCodeFor(status);
}

int UsageError(const std::string& message) {
  std::cerr << "fabloc: " << message << "\nRun with --help for more information.\n";
  return kExitUsage;
}

std::string ToJson(const google::protobuf::Message& message, bool pretty) {
  google::protobuf::util::JsonPrintOptions print;
  print.add_whitespace = pretty;
  print.always_print_primitive_fields = true;
  std::string out;
  (void)google::protobuf::util::MessageToJsonString(message, &out, print);
  return out;
}

}  // namespace fabloc::cli
