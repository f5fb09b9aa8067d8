// RunLoad: a closed-loop load generator for Localize, over gRPC or HTTP.
//
// Closed loop: each of `in_flight` callers sends a request, waits for the answer, and sends the
// next one at once, cycling through `requests`. Over gRPC the callers are spread over
// `connections` channels (distinct TCP connections) and driven by gRPC's callback API, so a few
// threads keep many calls in flight. Over HTTP each connection is one thread with one keep-alive
// connection and one call in flight (HTTP/1.1 does not pipeline), so in_flight = connections.
// Requests started during the warm-up are not counted.
#pragma once

#include <chrono>
#include <cstdint>
#include <vector>

#include "client/client.h"
#include "client/latency_recorder.h"
#include "core/status.h"
#include "fabloc/v1/localizer.pb.h"

namespace fabloc::cli {

// The call a load sends. kHealthCheck is gRPC's standard grpc.health.v1.Health/Check: the same
// server's gRPC stack with no work behind it, the ceiling Localize is compared with.
enum class LoadCall { kLocalize, kHealthCheck };

struct LoadOptions {
  client::Protocol protocol = client::Protocol::kGrpc;
  LoadCall call = LoadCall::kLocalize;  // kHealthCheck: gRPC only
  client::ClientOptions client;
  std::vector<fabloc::v1::LocalizeRequest> requests;  // cycled; must not be empty
  int connections = 4;
  int in_flight = 0;  // gRPC calls in flight in all; 0 = 8 per connection. HTTP: = connections
  std::chrono::milliseconds duration{10'000};  // measured time, after the warm-up
  uint64_t max_requests = 0;  // when > 0, stop after this many requests (no warm-up) instead
  std::chrono::milliseconds warmup{500};
};

struct LoadResult {
  LatencySummary latency;
  double seconds = 0;  // measured wall time
  double requests_per_second = 0;  // successful requests per measured second
  int connections = 0;
  int in_flight = 0;
};

// Errors: INVALID_ARGUMENT for empty requests or non-positive counts, a bad address, or a health
// check over HTTP.
// Failed requests are not an error of the run: they are counted in LoadResult::latency.
StatusOr<LoadResult> RunLoad(const LoadOptions& options);

}  // namespace fabloc::cli
