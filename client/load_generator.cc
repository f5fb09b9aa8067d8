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

// What the callers send: the single requests, or the batches made of them, and over HTTP their
// JSON bodies. Made before the clock starts.
struct Work {
  const LoadOptions* options = nullptr;
  std::vector<fabloc::v1::LocalizeBatchRequest> batches;  // kLocalizeBatch only
  std::vector<std::string> http_bodies;                   // HTTP only, one per request or batch
  bool batch() const { return options->call == LoadCall::kLocalizeBatch; }
  size_t size() const { return batch() ? batches.size() : options->requests.size(); }
};

// Groups `options.requests` into calls of batch_size consecutive scans, the last one filled up
// from the first requests, so every scan is sent about equally often.
std::vector<fabloc::v1::LocalizeBatchRequest> MakeBatches(const LoadOptions& options) {
  const size_t size = static_cast<size_t>(options.batch_size);
  std::vector<fabloc::v1::LocalizeBatchRequest> batches((options.requests.size() + size - 1) / size);
  for (size_t b = 0; b < batches.size(); ++b) {
    fabloc::v1::LocalizeBatchRequest& batch = batches[b];
    batch.set_site(options.requests[b].site());
    for (size_t i = 0; i < size; ++i) {
      fabloc::v1::LocalizeRequest* scan = batch.add_scans();
      *scan = options.requests[(b * size + i) % options.requests.size()];
      scan->clear_site();  // the batch's site
    }
  }
  return batches;
}

// One gRPC call of `work` item `index`; `done(status)` runs on a gRPC thread when it ends.
// Owns what the call needs until then.
class GrpcCall {
 public:
  template <typename Done>
  static void Start(const Work& work, fabloc::v1::Localizer::Stub* stub, grpc::GenericStub* health,
                    size_t index, std::unique_ptr<GrpcCall>* slot, Done done) {
    auto call = std::make_unique<GrpcCall>();
    GrpcCall* c = call.get();
    *slot = std::move(call);
    client::PrepareContext(work.options->client, work.options->client.timeout, &c->context_);
    auto finished = [done = std::move(done)](grpc::Status status) mutable { done(status); };
    if (health != nullptr) {
      static const grpc::Slice empty;
      c->health_request_ = grpc::ByteBuffer(&empty, 1);  // HealthCheckRequest{service: ""}: no bytes
      health->UnaryCall(&c->context_, "/grpc.health.v1.Health/Check", grpc::StubOptions(),
                        &c->health_request_, &c->health_response_, std::move(finished));
    } else if (work.batch()) {
      stub->async()->LocalizeBatch(&c->context_, &work.batches[index % work.batches.size()],
                                   &c->batch_response_, std::move(finished));
    } else {
      const auto& requests = work.options->requests;
      stub->async()->Localize(&c->context_, &requests[index % requests.size()], &c->response_,
                              std::move(finished));
    }
  }

 private:
  grpc::ClientContext context_;
  fabloc::v1::LocalizeResponse response_;
  fabloc::v1::LocalizeBatchResponse batch_response_;
  grpc::ByteBuffer health_request_;
  grpc::ByteBuffer health_response_;
};

// The gRPC stubs of one run, one pair per channel.
struct GrpcStubs {
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  std::vector<std::unique_ptr<fabloc::v1::Localizer::Stub>> stubs;
  std::vector<std::unique_ptr<grpc::GenericStub>> health;

  static StatusOr<GrpcStubs> Connect(const LoadOptions& options) {
    GrpcStubs out;
    for (int i = 0; i < options.connections; ++i) {
      StatusOr<std::shared_ptr<grpc::Channel>> channel = client::NewGrpcChannel(options.client, i);
      if (!channel.ok()) return channel.status();
      out.channels.push_back(*channel);
      out.stubs.push_back(fabloc::v1::Localizer::NewStub(*channel));
      out.health.push_back(std::make_unique<grpc::GenericStub>(*channel));
    }
    return out;
  }
  fabloc::v1::Localizer::Stub* stub(size_t i) const { return stubs[i % stubs.size()].get(); }
  grpc::GenericStub* health_stub(const LoadOptions& options, size_t i) const {
    return options.call == LoadCall::kHealthCheck ? health[i % health.size()].get() : nullptr;
  }
};

// One closed-loop gRPC caller: one call in flight at a time, the next started from the previous
// one's callback.
struct GrpcCaller {
  const Work* work = nullptr;
  const GrpcStubs* stubs = nullptr;
  size_t channel = 0;
  StopRule* stop = nullptr;
  Latch* latch = nullptr;
  LatencyRecorder recorder;
  size_t next = 0;
  std::unique_ptr<GrpcCall> call;
  Clock::time_point started;

  void Issue() {
    if (!stop->TakeOne()) {
      latch->CountDown();
      return;
    }
    started = Clock::now();
    GrpcCall::Start(*work, stubs->stub(channel), stubs->health_stub(*work->options, channel), next++,
                    &call, [this](const grpc::Status& status) { OnDone(status); });
  }

  void OnDone(const grpc::Status& status) {
    const Clock::time_point now = Clock::now();
    if (stop->Counts(started)) {
      if (status.ok()) {
        recorder.RecordOk(now - started);
      } else {
        recorder.RecordError(client::FromGrpcStatus(status, work->options->client.address));
      }
    }
    Issue();
  }
};

StatusOr<std::vector<LatencyRecorder>> RunGrpc(const Work& work, int in_flight, StopRule* stop,
                                               Clock::time_point end) {
  StatusOr<GrpcStubs> stubs = GrpcStubs::Connect(*work.options);
  if (!stubs.ok()) return stubs.status();
  Latch latch(in_flight);
  std::vector<std::unique_ptr<GrpcCaller>> callers;
  for (int i = 0; i < in_flight; ++i) {
    auto caller = std::make_unique<GrpcCaller>();
    caller->work = &work;
    caller->stubs = &*stubs;
    caller->channel = static_cast<size_t>(i);
    caller->stop = stop;
    caller->latch = &latch;
    caller->next = static_cast<size_t>(i) * 7919;
    callers.push_back(std::move(caller));
  }
  for (auto& caller : callers) caller->Issue();
  if (work.options->max_requests == 0) {
    latch.WaitUntil(end);
    stop->Stop();
  }
  latch.Wait();
  std::vector<LatencyRecorder> recorders;
  for (auto& caller : callers) recorders.push_back(std::move(caller->recorder));
  return recorders;
}

// When the k-th request of an open loop is due.
Clock::time_point DueTime(Clock::time_point start, double rate, uint64_t k) {
  return start + std::chrono::duration_cast<Clock::duration>(
                     std::chrono::duration<double>(static_cast<double>(k) / rate));
}

// Open loop over gRPC: one thread sends each request when it is due; answers are recorded from
// gRPC's threads, latency from the due time. A finished call is destroyed by the sending thread,
// never inside its own callback.
StatusOr<std::vector<LatencyRecorder>> RunGrpcOpen(const Work& work, int max_outstanding,
                                                   StopRule* stop, Clock::time_point start,
                                                   Clock::time_point end) {
  StatusOr<GrpcStubs> stubs = GrpcStubs::Connect(*work.options);
  if (!stubs.ok()) return stubs.status();
  struct Shared {
    std::mutex mu;
    std::condition_variable changed;
    int outstanding = 0;                              // guarded by mu
    LatencyRecorder recorder;                         // guarded by mu
    std::vector<std::unique_ptr<GrpcCall>> finished;  // guarded by mu
  };
  Shared shared;
  const LoadOptions& options = *work.options;
  std::vector<std::unique_ptr<GrpcCall>> to_free;
  for (uint64_t k = 0;; ++k) {
    const Clock::time_point due = DueTime(start, options.rate, k);
    if (options.max_requests == 0 && due >= end) break;
    if (!stop->TakeOne()) break;
    std::this_thread::sleep_until(due);
    {
      std::unique_lock<std::mutex> lock(shared.mu);
      shared.changed.wait(lock, [&] { return shared.outstanding < max_outstanding; });
      ++shared.outstanding;
      to_free.swap(shared.finished);
    }
    to_free.clear();
    auto slot = std::make_shared<std::unique_ptr<GrpcCall>>();
    const bool counts = stop->Counts(due);
    GrpcCall::Start(work, stubs->stub(k), stubs->health_stub(options, k), k * 7919, slot.get(),
                    [&shared, &options, slot, due, counts](const grpc::Status& status) {
                      const Clock::time_point now = Clock::now();
                      std::lock_guard<std::mutex> lock(shared.mu);
                      if (counts) {
                        if (status.ok()) {
                          shared.recorder.RecordOk(now - due);
                        } else {
                          shared.recorder.RecordError(
                              client::FromGrpcStatus(status, options.client.address));
                        }
                      }
                      shared.finished.push_back(std::move(*slot));
                      --shared.outstanding;
                      shared.changed.notify_all();
                    });
  }
  std::unique_lock<std::mutex> lock(shared.mu);
  shared.changed.wait(lock, [&] { return shared.outstanding == 0; });
  shared.finished.clear();
  std::vector<LatencyRecorder> recorders;
  recorders.push_back(std::move(shared.recorder));
  return recorders;
}

// Over HTTP both loops run one thread per connection. Closed: each sends its next request when
// its answer arrives. Open (rate > 0): each takes the next due request, waits for its due time and
// sends it; latency counts from the due time.
StatusOr<std::vector<LatencyRecorder>> RunHttp(const Work& work, StopRule* stop,
                                               Clock::time_point start, Clock::time_point end) {
  const LoadOptions& options = *work.options;
  const std::vector<std::string>& bodies = work.http_bodies;
  std::vector<std::unique_ptr<client::HttpClient>> clients;
  for (int i = 0; i < options.connections; ++i) {
    StatusOr<std::unique_ptr<client::HttpClient>> http = client::HttpClient::Create(options.client);
    if (!http.ok()) return http.status();
    clients.push_back(std::move(http).value());
  }
  const bool open = options.rate > 0;
  std::atomic<uint64_t> next_due{0};
  std::vector<LatencyRecorder> recorders(options.connections);
  std::vector<std::thread> threads;
  for (int i = 0; i < options.connections; ++i) {
    threads.emplace_back([&, i] {
      std::string response;
      size_t next = static_cast<size_t>(i) * 7919;
      while (true) {
        Clock::time_point started;
        if (open) {
          const uint64_t k = next_due.fetch_add(1, std::memory_order_relaxed);
          started = DueTime(start, options.rate, k);
          if (options.max_requests == 0 && started >= end) break;
          if (!stop->TakeOne()) break;
          next = k * 7919;
          std::this_thread::sleep_until(started);
        } else {
          if (!stop->TakeOne()) break;
          started = Clock::now();
        }
        const size_t index = next++ % bodies.size();
        const std::string& site = work.batch() ? work.batches[index].site() : options.requests[index].site();
        Status status = work.batch() ? clients[i]->LocalizeBatchJson(site, bodies[index], &response)
                                     : clients[i]->LocalizeJson(site, bodies[index], &response);
        if (!stop->Counts(started)) continue;
        if (status.ok()) {
          recorders[i].RecordOk(Clock::now() - started);
        } else {
          recorders[i].RecordError(status);
        }
      }
    });
  }
  if (options.max_requests == 0 && !open) {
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
  if (!(options.rate >= 0)) {
    return Status::InvalidArgument("bench: rate " + std::to_string(options.rate) +
                                   " requests/s; give a positive rate, or 0 for a closed loop");
  }
  if (options.call == LoadCall::kLocalizeBatch && options.batch_size <= 0) {
    return Status::InvalidArgument("bench: a batch call needs a batch size of at least 1, not " +
                                   std::to_string(options.batch_size));
  }
  const bool open = options.rate > 0;
  constexpr int kMaxOpenLoopOutstanding = 10'000;
  int in_flight = options.protocol == client::Protocol::kHttp ? options.connections
                  : options.in_flight > 0                     ? options.in_flight
                  : open                                      ? kMaxOpenLoopOutstanding
                                                              : 8 * options.connections;
  Work work;
  work.options = &options;
  if (work.batch()) work.batches = MakeBatches(options);
  if (options.protocol == client::Protocol::kHttp) {
    work.http_bodies.resize(work.size());
    for (size_t i = 0; i < work.size(); ++i) {
      if (work.batch()) {
        (void)google::protobuf::util::MessageToJsonString(work.batches[i], &work.http_bodies[i]);
      } else {
        (void)google::protobuf::util::MessageToJsonString(options.requests[i], &work.http_bodies[i]);
      }
    }
  }
  const Clock::time_point start = Clock::now();
  const bool by_count = options.max_requests > 0;
  const Clock::time_point measure_from = by_count ? start : start + options.warmup;
  const Clock::time_point end = measure_from + options.duration;
  StopRule stop(measure_from, options.max_requests);

  StatusOr<std::vector<LatencyRecorder>> recorders =
      options.protocol == client::Protocol::kHttp ? RunHttp(work, &stop, start, end)
      : open                                      ? RunGrpcOpen(work, in_flight, &stop, start, end)
                                                  : RunGrpc(work, in_flight, &stop, end);
  if (!recorders.ok()) return recorders.status();
  const Clock::time_point finished = Clock::now();

  LoadResult result;
  result.latency = LatencyRecorder::Summarize(*recorders);
  result.seconds = std::chrono::duration<double>(finished - measure_from).count();
  result.requests_per_second = result.seconds > 0 ? result.latency.ok / result.seconds : 0;
  result.scans_per_second =
      result.requests_per_second * (work.batch() ? options.batch_size : 1);
  result.offered_rate = options.rate;
  result.connections = options.connections;
  result.in_flight = in_flight;
  return result;
}

}  // namespace fabloc::cli
