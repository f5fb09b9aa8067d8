// RunLoad: a load generator for Localize (or LocalizeBatch), over gRPC or HTTP, closed or open loop.
//
// Closed loop (rate 0): each of `in_flight` callers sends a request, waits for the answer, and
// sends the next one at once, cycling through `requests`. Over gRPC the callers are spread over
// `connections` channels (distinct TCP connections) and driven by gRPC's callback API, so a few
// threads keep many calls in flight. Over HTTP each connection is one thread with one keep-alive
// connection and one call in flight (HTTP/1.1 does not pipeline), so in_flight = connections.
//
// Open loop (rate > 0): request k is due at start + k / rate whatever the answers do, and its
// latency is counted from that due time, so a server that falls behind shows the wait in the
// percentiles instead of slowing the load (no coordinated omission). Over gRPC a due request is
// sent at once, up to `in_flight` calls outstanding (0: 10,000); over HTTP the next free one of
// the `connections` sends it, and waiting for a free connection counts as latency too.
//
// Requests started (closed) or due (open) during the warm-up are not counted.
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
// kLocalizeBatch sends LocalizeBatch calls of `batch_size` consecutive requests each.
enum class LoadCall { kLocalize, kHealthCheck, kLocalizeBatch };

struct LoadOptions {
  client::Protocol protocol = client::Protocol::kGrpc;
  LoadCall call = LoadCall::kLocalize;  // kHealthCheck: gRPC only
  client::ClientOptions client;
  std::vector<fabloc::v1::LocalizeRequest> requests;  // cycled; must not be empty
  int connections = 4;
  // gRPC calls in flight in all; 0 = 8 per connection (closed loop) or at most 10,000 (open
  // loop). HTTP: = connections.
  int in_flight = 0;
  double rate = 0;      // requests (calls) per second in all, open loop; 0 = closed loop
  int batch_size = 0;   // scans per call of kLocalizeBatch (at least 1)
  std::chrono::milliseconds duration{10'000};  // measured time, after the warm-up
  uint64_t max_requests = 0;  // when > 0, stop after this many requests (no warm-up) instead
  std::chrono::milliseconds warmup{500};
};

struct LoadResult {
  LatencySummary latency;
  double seconds = 0;  // measured wall time
  double requests_per_second = 0;  // successful requests (calls) per measured second
  double scans_per_second = 0;     // scans answered per measured second: batch_size per batch call
  double offered_rate = 0;         // open loop: the rate asked for; 0 for a closed loop
  int connections = 0;
  int in_flight = 0;
};

// Errors: INVALID_ARGUMENT for empty requests or non-positive counts, a negative rate, a batch
// call without a batch size, a bad address, or a health check over HTTP.
// Failed requests are not an error of the run: they are counted in LoadResult::latency.
StatusOr<LoadResult> RunLoad(const LoadOptions& options);

}  // namespace fabloc::cli
