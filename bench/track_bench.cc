// The cost of a tracked localize against a single-scan one, on one model of the benchmark data
// (FABLOC_BENCH_DATA; the bundled UJIIndoorLoc training set by default, fixed detector): the data's
// own tracks (track_sequences.h) replayed scan by scan, each scan answered alone (SiteModel::Localize)
// and in its track through the token code path (LocalizeInTrack: token parsed, MAC checked, filter
// step, next token issued), alternately in one run. Reports microseconds per scan of each and their
// ratio, and what replaying each track as a log (track_replay.h) adds per scan. Run it on a site
// whose filter is on (its fit gained on held-out walks, e.g. WiFine's train.csv.gz) to measure the
// filter's full step; `filter_on` says which it was.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "bench/bench_support.h"
#include "core/site_model.h"
#include "core/track_filter.h"
#include "core/track_replay.h"
#include "core/track_sequences.h"
#include "core/track_session.h"

namespace fabloc::bench {
namespace {

double Micros(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - since).count();
}

void BM_TrackedVersusSingle(benchmark::State& state) {
  const SiteModel& model = BundledModel();
  const std::vector<LabelledScan>& scans = UjiScans();
  const std::vector<std::vector<size_t>> tracks = SplitIntoTracks(scans);
  const LocalizeOptions options;
  double single_us = 0.0, tracked_us = 0.0, replay_us = 0.0;
  size_t count = 0, failed = 0;
  std::vector<ReplayedScan> replay;
  for (auto _ : state) {
    for (const std::vector<size_t>& track : tracks) {
      std::string token;
      replay.clear();
      for (size_t i : track) {
        auto start = std::chrono::steady_clock::now();
        auto alone = model.Localize(scans[i].readings, options);
        single_us += Micros(start);
        benchmark::DoNotOptimize(alone);
        TrackScan scan;
        scan.site = "bench";
        scan.model_version = "1";
        scan.token = token;
        scan.timestamp_ms = 1'000'000'000'000 + scans[i].timestamp * 1000;
        scan.now_ms = scan.timestamp_ms;
        start = std::chrono::steady_clock::now();
        auto step = LocalizeInTrack(model, scan, scans[i].readings, options);
        tracked_us += Micros(start);
        if (step.ok()) {
          replay.push_back(ReplayedScan{step->result.location, step->result.accuracy_m, scan.timestamp_ms,
                                        token.empty() || step->reset != TrackResetReason::kNone});
          token = std::move(step->token);
        } else {
          ++failed;
          token.clear();
        }
        ++count;
      }
      const auto start = std::chrono::steady_clock::now();
      ReplayTrack(&replay);
      replay_us += Micros(start);
      benchmark::DoNotOptimize(replay);
    }
  }
  state.counters["scans"] = static_cast<double>(count);
  state.counters["failed"] = static_cast<double>(failed);
  state.counters["single_us"] = single_us / static_cast<double>(count);
  state.counters["tracked_us"] = tracked_us / static_cast<double>(count);
  state.counters["tracked_over_single"] = tracked_us / single_us;
  state.counters["replay_us"] = replay_us / static_cast<double>(count);  // the replay's own, per scan
  state.counters["replay_over_tracked"] = replay_us / tracked_us;
  state.counters["filter_on"] = TrackParamsOf(model).enabled ? 1.0 : 0.0;
}

BENCHMARK(BM_TrackedVersusSingle)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace fabloc::bench

BENCHMARK_MAIN();
