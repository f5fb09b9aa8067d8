// Query benchmarks on one model of the full UJIIndoorLoc training set (all 19,937 scans, 5 dBm
// bins): per-query latency of the fast engine (p50/p99 counters, and each query's least over a few
// rounds, default answer beside top-1, on this model and on the one the server serves for its
// default site), the reference engine on the same
// queries with the speed ratio and a check that both give the same log-likelihoods and answers, the
// served default answer's throughput from several threads at once (the engine's own ceiling), and
// the model's resident and file size.
#include <benchmark/benchmark.h>

#include <time.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <thread>
#include <utility>
#include <vector>

#include "bench/bench_support.h"
#include "core/knn.h"
#include "core/knn_gain_offset.h"
#include "core/site_model_impl.h"
#include "core/site_model.h"

namespace fabloc::bench {
namespace {

constexpr double kMB = 1024.0 * 1024.0;

// Every 19th training scan with each RSSI moved by a deterministic -3..+3 dB, so queries are like
// the training data but no query is an exact copy of a place; or, with FABLOC_BENCH_QUERIES
// (QueryScans), that file's scans as they are, e.g. a site's held-out scans for the model
// FABLOC_BENCH_MODEL names.
const std::vector<std::vector<Reading>>& Queries() {
  static const std::vector<std::vector<Reading>> queries = [] {
    std::vector<std::vector<Reading>> out;
    if (const std::vector<LabelledScan>* held_out = QueryScans()) {
      for (const LabelledScan& scan : *held_out) out.push_back(scan.readings);
      return out;
    }
    uint64_t state = 7;
    const auto& scans = UjiScans();
    for (size_t i = 0; i < scans.size(); i += 19) {
      std::vector<Reading> readings = scans[i].readings;
      for (Reading& r : readings) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        r.rssi_dbm += static_cast<double>((state >> 33) % 7) - 3.0;
      }
      out.push_back(std::move(readings));
    }
    return out;
  }();
  return queries;
}

void Prepare(const benchmark::State&) {
  BundledModel();
  Queries();
}

// range(1) of the benchmarks that take it: 0 = the bundled model (the paper's detector, fixed), 1 =
// the model the server serves for its default site (ServedModel: tuned, or FABLOC_BENCH_MODEL).
const SiteModel& ModelOf(const benchmark::State& state) {
  return state.range(1) == 0 ? BundledModel() : ServedModel();
}

void PrepareBoth(const benchmark::State& state) {
  ModelOf(state);
  Queries();
}

double Microseconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - since).count();
}

// One query per iteration, cycling through the queries; range(0): 0 = posterior answer (the
// default), 1 = top-1; range(1): 0 = fast engine, 1 = reference engine.
void BM_Localize(benchmark::State& state) {
  const SiteModel& model = BundledModel();
  const auto& queries = Queries();
  LocalizeOptions options;
  options.answer = state.range(0) == 0 ? AnswerMode::kPosterior : AnswerMode::kTop1;
  options.engine = state.range(1) == 0 ? EngineKind::kFast : EngineKind::kReference;
  std::vector<double> latencies;
  latencies.reserve(static_cast<size_t>(state.max_iterations));
  size_t next = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    auto result = model.Localize(queries[next], options);
    latencies.push_back(Microseconds(start));
    if (!result.ok()) {
      state.SkipWithError(result.status().ToString().c_str());
      return;
    }
    benchmark::DoNotOptimize(result->location);
    next = (next + 1) % queries.size();
  }
  state.counters["places"] = model.info().places;
  state.counters["features"] = model.info().features;
  state.counters["p50_us"] = Quantile(latencies, 0.50);
  state.counters["p99_us"] = Quantile(latencies, 0.99);
}

// The default answer and top-1 on every query, alternating, `range(0)` rounds: each query's least
// latency over the rounds, for both answers (p50 and mean of those). On a shared machine the least
// of a few rounds is the engine's own cost, which a single run's quantiles mix with the
// scheduler's; the ratio of the two answers compares them in the same conditions.
void BM_LeastOfRounds(benchmark::State& state) {
  const SiteModel& model = ModelOf(state);
  const auto& queries = Queries();
  LocalizeOptions posterior, top1;
  top1.answer = AnswerMode::kTop1;
  std::vector<double> least_posterior(queries.size(), INFINITY), least_top1(queries.size(), INFINITY);
  for (auto _ : state) {
    for (int64_t round = 0; round < state.range(0); ++round) {
      for (size_t q = 0; q < queries.size(); ++q) {
        auto start = std::chrono::steady_clock::now();
        auto a = model.Localize(queries[q], posterior);
        least_posterior[q] = std::min(least_posterior[q], Microseconds(start));
        start = std::chrono::steady_clock::now();
        auto b = model.Localize(queries[q], top1);
        least_top1[q] = std::min(least_top1[q], Microseconds(start));
        if (!a.ok() || !b.ok()) {
          state.SkipWithError("localize failed");
          return;
        }
        benchmark::DoNotOptimize(a->location);
        benchmark::DoNotOptimize(b->location);
      }
    }
  }
  auto mean = [](const std::vector<double>& v) {
    double sum = 0.0;
    for (double x : v) sum += x;
    return sum / static_cast<double>(v.size());
  };
  state.counters["default_mean_us"] = mean(least_posterior);
  state.counters["top1_mean_us"] = mean(least_top1);
  state.counters["default_p50_us"] = Quantile(least_posterior, 0.50);
  state.counters["top1_p50_us"] = Quantile(least_top1, 0.50);
  state.counters["default_p99_us"] = Quantile(least_posterior, 0.99);
  state.counters["top1_p99_us"] = Quantile(least_top1, 0.99);
  state.counters["default_over_top1"] = state.counters["default_p50_us"] / state.counters["top1_p50_us"];
}

// The raw-RSSI kNN baseline (core/knn.h) alone over every training scan, as the default answer's
// kNN share runs it: each query's least latency over `range(0)` rounds, p50, p99 and mean.
void BM_RawKnn(benchmark::State& state) {
  static const std::unique_ptr<KnnLocalizer> knn = [] {
    auto built = KnnLocalizer::Build(UjiScans(), KnnOptions());
    return built.ok() ? std::move(built).value() : nullptr;
  }();
  if (!knn) {
    state.SkipWithError("kNN build failed");
    return;
  }
  const auto& queries = Queries();
  std::vector<double> least(queries.size(), INFINITY);
  for (auto _ : state) {
    for (int64_t round = 0; round < state.range(0); ++round) {
      for (size_t q = 0; q < queries.size(); ++q) {
        const auto start = std::chrono::steady_clock::now();
        auto answer = knn->Localize(queries[q]);
        least[q] = std::min(least[q], Microseconds(start));
        benchmark::DoNotOptimize(answer);  // a scan hearing no access point is an error, timed too
      }
    }
  }
  double sum = 0.0;
  for (double x : least) sum += x;
  state.counters["knn_mean_us"] = sum / static_cast<double>(least.size());
  state.counters["knn_p50_us"] = Quantile(least, 0.50);
  state.counters["knn_p99_us"] = Quantile(least, 0.99);
}

// The served model's raw-RSSI kNN gain search alone (knn_gain_offset.h, at the model's fitted
// range), beside one unshifted kNN pass on the same database: each query's least latency over
// `range(0)` rounds, the two alternating. `shifts_differ` counts the queries whose answer is not,
// bit for bit, the best of one Localize per shift (the search's contract, knn.h).
void BM_ServedKnnGainSearch(benchmark::State& state) {
  const SiteModel::Impl& impl = ServedModel().impl();
  if (!impl.knn) {
    state.SkipWithError("the served model has no raw-RSSI kNN database");
    return;
  }
  const KnnLocalizer& knn = *impl.knn;
  const double range = impl.answer.knn_offset_range_db;
  const auto& queries = Queries();
  std::vector<double> least_search(queries.size(), INFINITY), least_pass(queries.size(), INFINITY);
  for (auto _ : state) {
    for (int64_t round = 0; round < state.range(0); ++round) {
      for (size_t q = 0; q < queries.size(); ++q) {
        auto start = std::chrono::steady_clock::now();
        auto searched = LocalizeAtBestOffset(knn, queries[q], range);
        least_search[q] = std::min(least_search[q], Microseconds(start));
        start = std::chrono::steady_clock::now();
        auto pass = knn.Localize(queries[q]);
        least_pass[q] = std::min(least_pass[q], Microseconds(start));
        benchmark::DoNotOptimize(searched);
        benchmark::DoNotOptimize(pass);
      }
    }
  }
  size_t differing = 0;
  const double shifts[] = {0.0, -range, -0.5 * range, 0.5 * range, range};
  for (const std::vector<Reading>& query : queries) {
    StatusOr<KnnAnswer> want = knn.Localize(query);
    std::vector<Reading> shifted = query;
    for (size_t j = 1; range > 0.0 && want.ok() && j < std::size(shifts); ++j) {
      for (size_t i = 0; i < query.size(); ++i) shifted[i].rssi_dbm = query[i].rssi_dbm + shifts[j];
      StatusOr<KnnAnswer> answer = knn.Localize(shifted);
      if (answer.ok() && answer->mean_distance < want->mean_distance) want = std::move(answer);
    }
    StatusOr<KnnAnswer> got = LocalizeAtBestOffset(knn, query, range);
    if (got.ok() != want.ok()) {
      ++differing;
    } else if (got.ok()) {
      differing += got->location.building != want->location.building || got->location.floor != want->location.floor ||
                   got->location.x != want->location.x || got->location.y != want->location.y ||
                   got->floor_votes != want->floor_votes || got->mean_distance != want->mean_distance;
    }
  }
  state.counters["range_db"] = range;
  state.counters["search_p50_us"] = Quantile(least_search, 0.50);
  state.counters["search_p99_us"] = Quantile(least_search, 0.99);
  state.counters["pass_p50_us"] = Quantile(least_pass, 0.50);
  state.counters["pass_p99_us"] = Quantile(least_pass, 0.99);
  state.counters["search_over_pass"] = state.counters["search_p50_us"] / state.counters["pass_p50_us"];
  state.counters["shifts_differ"] = static_cast<double>(differing);
}

// Fast against reference on the same queries in the same run: mean per-query time of each, the
// ratio, the largest relative log-likelihood difference over every place, and how many answers
// (building, floor, position) differ.
void BM_FastVersusReference(benchmark::State& state) {
  const SiteModel& model = ModelOf(state);
  const auto& queries = Queries();
  const size_t count = static_cast<size_t>(state.range(0));
  LocalizeOptions fast, reference;
  reference.engine = EngineKind::kReference;
  double fast_us = 0.0, reference_us = 0.0, max_relative = 0.0;
  size_t fast_runs = 0, reference_runs = 0, differing = 0;
  constexpr int kFastRepeats = 20;
  for (auto _ : state) {
    for (size_t q = 0; q < count; ++q) {
      const auto& readings = queries[q * (queries.size() / count)];
      auto start = std::chrono::steady_clock::now();
      auto slow = model.Localize(readings, reference);
      reference_us += Microseconds(start);
      ++reference_runs;
      StatusOr<LocalizeResult> quick = Status::Internal("not run");
      start = std::chrono::steady_clock::now();
      for (int r = 0; r < kFastRepeats; ++r) quick = model.Localize(readings, fast);
      fast_us += Microseconds(start);
      fast_runs += kFastRepeats;
      if (!slow.ok() || !quick.ok()) {
        state.SkipWithError("localize failed");
        return;
      }
      differing += slow->location.building != quick->location.building || slow->location.floor != quick->location.floor ||
                   std::abs(slow->location.x - quick->location.x) > 1e-6 ||
                   std::abs(slow->location.y - quick->location.y) > 1e-6;
      // Every place's log-likelihood, outside the timings.
      LocalizeOptions all_fast = fast, all_reference = reference;
      all_fast.top_k = all_reference.top_k = static_cast<int>(model.info().places);
      auto a = model.Localize(readings, all_fast);
      auto b = model.Localize(readings, all_reference);
      std::vector<double> by_place(model.info().places);
      for (const PlaceMatch& m : b->matches) by_place[m.place_id] = m.log_likelihood;
      for (const PlaceMatch& m : a->matches) {
        const double ref = by_place[m.place_id];
        max_relative = std::max(max_relative, std::abs(m.log_likelihood - ref) / std::max(1e-300, std::abs(ref)));
      }
    }
  }
  const double fast_mean = fast_us / static_cast<double>(fast_runs);
  const double reference_mean = reference_us / static_cast<double>(reference_runs);
  state.counters["fast_us"] = fast_mean;
  state.counters["reference_us"] = reference_mean;
  state.counters["speedup"] = reference_mean / fast_mean;
  state.counters["max_rel_diff"] = max_relative;
  state.counters["answers_differ"] = static_cast<double>(differing);
  state.counters["queries"] = static_cast<double>(reference_runs);
}

// CPU seconds the whole process has used.
double ProcessCpuSeconds() {
  timespec now{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &now);
  return static_cast<double>(now.tv_sec) + 1e-9 * static_cast<double>(now.tv_nsec);
}

// Localize calls per second, and CPU microseconds per call, of `threads` threads answering the
// queries in turn with the served default answer for `seconds`.
std::pair<double, double> ServedThroughput(int threads, double seconds) {
  const SiteModel& model = ServedModel();
  const auto& queries = Queries();
  std::atomic<bool> stop{false};
  std::atomic<int64_t> calls{0};
  const double cpu_start = ProcessCpuSeconds();
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::thread> workers;
  for (int t = 0; t < threads; ++t) {
    workers.emplace_back([&, t] {
      int64_t made = 0;
      // Each thread starts elsewhere in the queries, as independent clients would.
      for (size_t q = static_cast<size_t>(t) * 97; !stop.load(std::memory_order_relaxed); ++q, ++made) {
        auto answer = model.Localize(queries[q % queries.size()], LocalizeOptions());
        benchmark::DoNotOptimize(answer);
      }
      calls.fetch_add(made);
    });
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  stop = true;
  for (std::thread& worker : workers) worker.join();
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double cpu = ProcessCpuSeconds() - cpu_start;
  const auto made = static_cast<double>(calls.load());
  return {made / elapsed, made > 0 ? 1e6 * cpu / made : 0.0};
}

// The engine's own throughput ceiling on this machine, with no protocol in the way: the served
// default answer from `range(0)` threads at once for 3 s, beside one thread for as long in the same
// run (the reference). tools/wrk/measure.sh's localize rows are to be read against it.
void BM_ServedThroughput(benchmark::State& state) {
  constexpr double kSeconds = 3.0;
  std::pair<double, double> one, many;
  for (auto _ : state) {
    one = ServedThroughput(1, kSeconds);
    many = ServedThroughput(static_cast<int>(state.range(0)), kSeconds);
  }
  state.counters["localize_per_s"] = many.first;
  state.counters["cpu_us_per_localize"] = many.second;
  state.counters["one_thread_localize_per_s"] = one.first;
  state.counters["one_thread_cpu_us_per_localize"] = one.second;
  state.counters["over_one_thread"] = one.first > 0.0 ? many.first / one.first : 0.0;
}

// Resident bytes of the model (SiteModel::MemoryBytes) and the size of its model file.
void BM_ModelMemory(benchmark::State& state) {
  const SiteModel& model = BundledModel();
  size_t file_bytes = 0;
  for (auto _ : state) file_bytes = model.Serialize().size();
  state.counters["model_MB"] = static_cast<double>(model.MemoryBytes()) / kMB;
  state.counters["file_MB"] = static_cast<double>(file_bytes) / kMB;
  state.counters["places"] = model.info().places;
}

BENCHMARK(BM_Localize)->Setup(Prepare)->ArgNames({"top1", "reference"})
    ->Args({0, 0})->Args({1, 0})->Iterations(3000)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_Localize)->Setup(Prepare)->ArgNames({"top1", "reference"})
    ->Args({0, 1})->Iterations(10)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_LeastOfRounds)->Setup(PrepareBoth)->ArgNames({"rounds", "served"})
    ->Args({8, 0})->Args({8, 1})->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RawKnn)->Setup([](const benchmark::State&) { Queries(); })->ArgNames({"rounds"})->Arg(8)->Iterations(1)->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_ServedKnnGainSearch)->Setup([](const benchmark::State&) { ServedModel(); Queries(); })
    ->ArgNames({"rounds"})->Arg(8)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ServedThroughput)->Setup([](const benchmark::State&) { ServedModel(); Queries(); })
    ->ArgNames({"threads"})->Arg(2)->Arg(4)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_FastVersusReference)->Setup(PrepareBoth)->ArgNames({"queries", "served"})
    ->Args({12, 0})->Args({12, 1})->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ModelMemory)->Setup(Prepare)->Iterations(3)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace fabloc::bench

BENCHMARK_MAIN();
