// What every `fabloc` subcommand that talks to a server shares: the connection options
// (--server / --http / --grpc, --token, --tls-ca, --timeout), --json, exit codes and output helpers.
//
// Exit codes (printed by `fabloc --help`, documented in docs/cli.md; scripts may rely on them):
//   0  success
//   1  any other failure (the server refused the request, a bench run had failed requests, ...)
//   2  usage: unknown option, missing argument, malformed BSSID=RSSI, unreadable input file
//   3  not found: the site (or another named thing) does not exist
//   4  unavailable: the server could not be reached, or did not answer in time
#pragma once

#include <iostream>
#include <memory>
#include <string>

#include "client/client.h"
#include "core/status.h"

namespace CLI {
class App;
}

namespace google::protobuf {
class Message;
}

namespace fabloc::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;
inline constexpr int kExitNotFound = 3;
inline constexpr int kExitUnavailable = 4;

// Filled in by the command line (options on the top-level app, accepted before or after the
// subcommand). Not thread-safe.
struct GlobalOptions {
  std::string server;  // --server ADDR: "http[s]://host:port" is HTTP, "[grpc://]host:port" gRPC
  std::string http;    // --http HOST:PORT
  std::string grpc;    // --grpc HOST:PORT
  std::string token;   // --token, else $FABLOC_TOKEN
  std::string tls_ca;  // --tls-ca FILE, else $FABLOC_TLS_CA; turns TLS on
  std::string tls_server_name;  // --tls-server-name NAME
  bool tls = false;             // --tls (system roots unless --tls-ca)
  bool json = false;            // --json: machine-readable output on stdout
  double timeout_seconds = 10;  // --timeout
};

// Adds the options above to `app` (call before adding subcommands: it also turns on fallthrough
// so that they may follow the subcommand).
void AddGlobalOptions(CLI::App& app, GlobalOptions* options);

// The protocol and client options the flags (and $FABLOC_SERVER) select. Default: gRPC on
// 127.0.0.1:50051. Errors: INVALID_ARGUMENT when more than one of --server/--http/--grpc is given.
struct Endpoint {
  client::Protocol protocol = client::Protocol::kGrpc;
  client::ClientOptions options;
};
StatusOr<Endpoint> ResolveEndpoint(const GlobalOptions& options);

// ResolveEndpoint + NewClient. Returns kExitOk and sets `*out`, or prints the error and returns
// kExitUsage (a bad address, option or CA file is a usage error).
int Connect(const GlobalOptions& options, std::unique_ptr<client::Client>* out);

// The exit code for a failed operation (see the table above).
int ExitCodeFor(const Status& status);

// Prints "fabloc: <CODE>: <message>" on stderr and returns ExitCodeFor(status).
int Fail(const Status& status);

// Prints a usage error on stderr and returns kExitUsage.
int UsageError(const std::string& message);

// The proto3 JSON mapping of `message`, every field printed (zeros too), indented when `pretty`.
std::string ToJson(const google::protobuf::Message& message, bool pretty = true);

// Prints a successful answer: its JSON with --json, else `human(message)`. Returns kExitOk.
template <typename Message, typename Human>
int PrintAnswer(const GlobalOptions& global, const Message& message, Human human) {
  if (global.json) {
    std::cout << ToJson(message) << "\n";
  } else {
    human(message);
  }
  return kExitOk;
}

}  // namespace fabloc::cli
