// Scale benchmark: synthetic sites of 1, 5 and 20 copies of UJIIndoorLoc's campus
// (bench/synthetic_campus.h), each with its own access points and buildings. For each size it
// reports training time (fixed detector parameters, 2 threads), localize p50/p99 of the default
// answer over scans spread across every copy (and over the first copy's alone, copy0_p50_us and
// copy0_p99_us: the same work on one copy's share of the model), the model's bytes in memory and
// on disk, and the peak memory training adds (the scans are already loaded) and that serving takes
// (loading the model file and answering). Cost should grow no faster than the site: linearly for training and memory,
// flat for localize.
//
// FABLOC_SCALE_CSV_DIR=dir also writes each size's training and test sets there as UJIIndoorLoc
// CSVs (scale<k>-train.csv, scale<k>-test.csv) for measuring `fabloc eval`'s own peak memory:
//   /usr/bin/time -v build/bin/fabloc eval --train dir/scale5-train.csv
//     --test dir/scale5-test.csv --pzge 0.3135 --pzgne 0.0004   (one command line)
// The CSV layout has a column per access point, so a file of k copies is k^2 times the campus's.
//
// FABLOC_SCALE_MODEL_DIR=dir keeps each size's trained model there (scale<k>.fabloc) and, when the
// file is already there, serves it without training (train_s and train_peak_MB then read 0): the
// localize figures of two engines on the very same models, without training each time.
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench/bench_support.h"
#include "bench/synthetic_campus.h"
#include "core/site_model.h"

namespace fabloc::bench {
namespace {

constexpr double kMB = 1024.0 * 1024.0;
constexpr size_t kQueries = 2000;

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

void BM_ScaledSite(benchmark::State& state) {
  const int copies = static_cast<int>(state.range(0));
  const std::vector<LabelledScan> site = ReplicateCampus(UjiScans(), copies);
  if (const char* dir = std::getenv("FABLOC_SCALE_CSV_DIR"); dir != nullptr && *dir != '\0') {
    const std::string base = std::string(dir) + "/scale" + std::to_string(copies);
    Status written = WriteUjiCsv(site, base + "-train.csv");
    if (written.ok()) written = WriteUjiCsv(ReplicateCampus(UjiScans(), copies, 50), base + "-test.csv");
    if (!written.ok()) {
      state.SkipWithError(written.ToString().c_str());
      return;
    }
  }
  TrainOptions options;
  options.detector = DetectorParams{0.3135, 0.0004};
  options.threads = 2;
  const char* model_dir = std::getenv("FABLOC_SCALE_MODEL_DIR");
  const bool keep_model = model_dir != nullptr && *model_dir != '\0';
  const std::string model_path =
      keep_model ? std::string(model_dir) + "/scale" + std::to_string(copies) + ".fabloc"
                 : std::string(std::filesystem::temp_directory_path() /
                               ("fabloc-scale-bench-" + std::to_string(::getpid()) + ".fabloc"));
  const bool trained_before = keep_model && std::filesystem::exists(model_path);
  double train_seconds = 0, p50_us = 0, p99_us = 0, copy0_p50_us = 0, copy0_p99_us = 0;
  size_t train_peak = 0, serve_peak = 0, model_bytes = 0, file_bytes = 0;
  ModelInfo info;
  for (auto _ : state) {
    if (!trained_before) {
      PeakMemoryMeter meter;
      meter.Start();
      const Clock::time_point start = Clock::now();
      auto model = SiteModel::Train(site, options);
      train_seconds = SecondsSince(start);
      train_peak = meter.StopBytes();
      if (!model.ok()) {
        state.SkipWithError(model.status().ToString().c_str());
        return;
      }
      info = (*model)->info();
      model_bytes = (*model)->MemoryBytes();
      if (Status saved = SaveModelFile(**model, model_path); !saved.ok()) {
        state.SkipWithError(saved.ToString().c_str());
        return;
      }
      file_bytes = std::filesystem::file_size(model_path);
    }
    // Serving: a fresh load of the stored model, then answers, as a server does.
    PeakMemoryMeter meter;
    meter.Start();
    auto served = LoadModelFile(model_path);
    if (!served.ok()) {
      state.SkipWithError(served.status().ToString().c_str());
      return;
    }
    if (trained_before) {
      info = (*served)->info();
      model_bytes = (*served)->MemoryBytes();
      file_bytes = std::filesystem::file_size(model_path);
    }
    // Queries spread over every copy, then queries of the first copy alone: the same work per
    // query, over a model k times larger in the first and over one copy's share of it in the second,
    // so the two tell the engine's work from the memory traffic of a model beyond the caches.
    LocalizeOptions localize;
    auto latencies = [&](size_t span) {
      std::vector<double> latency_us;
      latency_us.reserve(kQueries);
      for (size_t q = 0; q < kQueries; ++q) {
        const LabelledScan& scan = site[(q * 7919) % span];
        if (scan.readings.empty()) continue;
        const Clock::time_point start = Clock::now();
        auto answer = (*served)->Localize(scan.readings, localize);
        latency_us.push_back(SecondsSince(start) * 1e6);
        benchmark::DoNotOptimize(answer);
      }
      return latency_us;
    };
    std::vector<double> spread = latencies(site.size());
    std::vector<double> one_copy = latencies(site.size() / static_cast<size_t>(copies));
    serve_peak = meter.StopBytes();
    p50_us = Quantile(spread, 0.50);
    p99_us = Quantile(spread, 0.99);
    copy0_p50_us = Quantile(one_copy, 0.50);
    copy0_p99_us = Quantile(one_copy, 0.99);
  }
  if (!keep_model) std::filesystem::remove(model_path);
  state.counters["copies"] = copies;
  state.counters["scans"] = static_cast<double>(site.size());
  state.counters["aps"] = info.access_points;
  state.counters["places"] = info.places;
  state.counters["train_s"] = train_seconds;
  state.counters["p50_us"] = p50_us;
  state.counters["p99_us"] = p99_us;
  state.counters["copy0_p50_us"] = copy0_p50_us;
  state.counters["copy0_p99_us"] = copy0_p99_us;
  state.counters["model_MB"] = static_cast<double>(model_bytes) / kMB;
  state.counters["file_MB"] = static_cast<double>(file_bytes) / kMB;
  state.counters["train_peak_MB"] = static_cast<double>(train_peak) / kMB;
  state.counters["serve_peak_MB"] = static_cast<double>(serve_peak) / kMB;
}

void LoadData(const benchmark::State&) { UjiScans(); }

BENCHMARK(BM_ScaledSite)->Setup(LoadData)->Arg(1)->Arg(5)->Arg(20)->Iterations(1)
    ->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace
}  // namespace fabloc::bench

BENCHMARK_MAIN();
