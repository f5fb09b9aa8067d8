// RunLoad: gRPC callers on the callback API over several channels; HTTP callers on threads.
#include "client/load_generator.h"

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <google/protobuf/util/json_util.h>
#include <grpcpp/generic/generic_stub.h>

#include "client/grpc_client.h"
#include "client/http_client.h"
#include "client/remote_status.h"
#include "fabloc/v1/localizer.grpc.pb.h"

namespace fabloc::cli {

namespace {

using Clock = std::chrono::steady_clock;

// When to stop issuing: at a deadline, or after a number of requests. Thread-safe.
class StopRule {
 public:
  StopRule(Clock::time_point measure_from, uint64_t max_requests)
      : measure_from_(measure_from), max_requests_(max_requests) {}

  // True when one more request may be started.
  bool TakeOne() {
    if (stopped_.load(std::memory_order_relaxed)) return false;
    if (max_requests_ == 0) return true;
    return issued_.fetch_add(1, std::memory_order_relaxed) < max_requests_;
  }
  void Stop() { stopped_.store(true); }
  // Whether a request started at `start` counts.
  bool Counts(Clock::time_point start) const { return start >= measure_from_; }

 private:
  const Clock::time_point measure_from_;
  const uint64_t max_requests_;
  std::atomic<bool> stopped_{false};
  std::atomic<uint64_t> issued_{0};
};

// Counts callers still running; Wait returns when all have ended. Thread-safe.
class Latch {
 public:
  explicit Latch(int count) : count_(count) {}
  void CountDown() {
    std::lock_guard<std::mutex> lock(mu_);
    if (--count_ == 0) done_.notify_all();
  }
  void Wait() {
    std::unique_lock<std::mutex> lock(mu_);
    done_.wait(lock, [this] { return count_ == 0; });
  }
  // Waits until all ended or `deadline`; true when all ended.
  bool WaitUntil(Clock::time_point deadline) {
    std::unique_lock<std::mutex> lock(mu_);
    return done_.wait_until(lock, deadline, [this] { return count_ == 0; });
  }

 private:
  std::mutex mu_;
  std::condition_variable done_;
  int count_;  // guarded by mu_
};

// One gRPC caller: one call in flight at a time, the next started from the previous one's callback.
struct GrpcCaller {
  fabloc::v1::Localizer::Stub* stub = nullptr;
  grpc::GenericStub* health = nullptr;  // set: send Health/Check instead of Localize
  const LoadOptions* options = nullptr;
  StopRule* stop = nullptr;
  Latch* latch = nullptr;
  LatencyRecorder recorder;
  size_t next = 0;
  std::unique_ptr<grpc::ClientContext> context;
  fabloc::v1::LocalizeResponse response;
  grpc::ByteBuffer health_request;  // HealthCheckRequest{service: ""}: no bytes
  grpc::ByteBuffer health_response;
  Clock::time_point started;

  void Issue() {
    if (!stop->TakeOne()) {
      latch->CountDown();
      return;
    }
    const fabloc::v1::LocalizeRequest& request = options->requests[next++ % options->requests.size()];
    context = std::make_unique<grpc::ClientContext>();
    client::PrepareContext(options->client, options->client.timeout, context.get());
    started = Clock::now();
    if (health != nullptr) {
      health->UnaryCall(context.get(), "/grpc.health.v1.Health/Check", grpc::StubOptions(),
                        &health_request, &health_response,
                        [this](grpc::Status status) { OnDone(status); });
      return;
    }
    stub->async()->Localize(context.get(), &request, &response,
                            [this](grpc::Status status) { OnDone(status); });
  }

  void OnDone(const grpc::Status& status) {
    const Clock::time_point now = Clock::now();
    if (stop->Counts(started)) {
      if (status.ok()) {
        recorder.RecordOk(now - started);
      } else {
        recorder.RecordError(client::FromGrpcStatus(status, options->client.address));
      }
    }
    Issue();
  }
};

StatusOr<std::vector<LatencyRecorder>> RunGrpc(const LoadOptions& options, int in_flight,
                                               StopRule* stop, Clock::time_point end) {
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  std::vector<std::unique_ptr<fabloc::v1::Localizer::Stub>> stubs;
  std::vector<std::unique_ptr<grpc::GenericStub>> generic_stubs;
  for (int i = 0; i < options.connections; ++i) {
    StatusOr<std::shared_ptr<grpc::Channel>> channel = client::NewGrpcChannel(options.client, i);
    if (!channel.ok()) return channel.status();
    channels.push_back(*channel);
    stubs.push_back(fabloc::v1::Localizer::NewStub(*channel));
    generic_stubs.push_back(std::make_unique<grpc::GenericStub>(*channel));
  }
  const grpc::Slice empty_slice;
  Latch latch(in_flight);
  std::vector<std::unique_ptr<GrpcCaller>> callers;
  for (int i = 0; i < in_flight; ++i) {
    auto caller = std::make_unique<GrpcCaller>();
    caller->stub = stubs[i % stubs.size()].get();
    if (options.call == LoadCall::kHealthCheck) {
      caller->health = generic_stubs[i % generic_stubs.size()].get();
      caller->health_request = grpc::ByteBuffer(&empty_slice, 1);
    }
    caller->options = &options;
    caller->stop = stop;
    caller->latch = &latch;
    caller->next = static_cast<size_t>(i) * 7919;
    callers.push_back(std::move(caller));
  }
  for (auto& caller : callers) caller->Issue();
  if (options.max_requests == 0) {
    latch.WaitUntil(end);
    stop->Stop();
  }
  latch.Wait();
  std::vector<LatencyRecorder> recorders;
  for (auto& caller : callers) recorders.push_back(std::move(caller->recorder));
  return recorders;
}

StatusOr<std::vector<LatencyRecorder>> RunHttp(const LoadOptions& options, StopRule* stop,
                                               Clock::time_point end) {
  std::vector<std::string> bodies;
  bodies.reserve(options.requests.size());
  for (const fabloc::v1::LocalizeRequest& request : options.requests) {
    std::string body;
    (void)google::protobuf::util::MessageToJsonString(request, &body);
    bodies.push_back(std::move(body));
  }
  std::vector<std::unique_ptr<client::HttpClient>> clients;
  for (int i = 0; i < options.connections; ++i) {
    StatusOr<std::unique_ptr<client::HttpClient>> http = client::HttpClient::Create(options.client);
    if (!http.ok()) return http.status();
    clients.push_back(std::move(http).value());
  }
  std::vector<LatencyRecorder> recorders(options.connections);
  std::vector<std::thread> threads;
  for (int i = 0; i < options.connections; ++i) {
    threads.emplace_back([&, i] {
      std::string response;
      size_t next = static_cast<size_t>(i) * 7919;
      while (stop->TakeOne()) {
        const size_t index = next++ % bodies.size();
        const Clock::time_point started = Clock::now();
        Status status = clients[i]->LocalizeJson(options.requests[index].site(), bodies[index],
                                                 &response);
        if (!stop->Counts(started)) continue;
        if (status.ok()) {
          recorders[i].RecordOk(Clock::now() - started);
        } else {
          recorders[i].RecordError(status);
        }
      }
    });
  }
  if (options.max_requests == 0) {
    std::this_thread::sleep_until(end);
    stop->Stop();
  }
  for (std::thread& thread : threads) thread.join();
  return recorders;
}

}  // namespace

StatusOr<LoadResult> RunLoad(const LoadOptions& options) {
  if (options.requests.empty()) return Status::InvalidArgument("bench: no requests to send");
  if (options.connections <= 0) return Status::InvalidArgument("bench: connections must be > 0");
  if (options.call == LoadCall::kHealthCheck && options.protocol != client::Protocol::kGrpc) {
    return Status::InvalidArgument(
        "bench: --call health is gRPC's Health/Check; over HTTP, load GET /healthz with wrk");
  }
  int in_flight = options.protocol == client::Protocol::kHttp ? options.connections
                  : options.in_flight > 0                     ? options.in_flight
                                                              : 8 * options.connections;
  const Clock::time_point start = Clock::now();
  const bool by_count = options.max_requests > 0;
  const Clock::time_point measure_from = by_count ? start : start + options.warmup;
  const Clock::time_point end = measure_from + options.duration;
  StopRule stop(measure_from, options.max_requests);

  StatusOr<std::vector<LatencyRecorder>> recorders =
      options.protocol == client::Protocol::kGrpc ? RunGrpc(options, in_flight, &stop, end)
                                                  : RunHttp(options, &stop, end);
  if (!recorders.ok()) return recorders.status();
  const Clock::time_point finished = Clock::now();

  LoadResult result;
  result.latency = LatencyRecorder::Summarize(*recorders);
  result.seconds = std::chrono::duration<double>(finished - measure_from).count();
  result.requests_per_second = result.seconds > 0 ? result.latency.ok / result.seconds : 0;
  result.connections = options.connections;
  result.in_flight = in_flight;
  return result;
}

}  // namespace fabloc::cli
