// Training benchmarks on the full UJIIndoorLoc training set at 5 dBm bins (520 access points x 22
// bins = 11,440 features; a trained model keeps only the 465 access points heard in training): the
// Chow-Liu tree alone (time, peak memory, and the ratio to a naive pairwise mutual-information
// pass) and the whole training protocol with fixed detector parameters (what `fabloc eval --pzge
// --pzgne` and the server's Train do before any tuning).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <set>
#include <string>
#include <vector>

#include "bench/bench_support.h"
#include "core/chow_liu.h"
#include "core/features.h"
#include "core/site_model.h"
#include "core/training_split.h"

namespace fabloc::bench {
namespace {

constexpr double kMB = 1024.0 * 1024.0;

struct FeatureSamples {
  std::vector<std::vector<uint32_t>> samples;
  uint32_t num_features = 0;
  std::vector<uint32_t> varying;  // features set in some but not all samples
};

// The UJIIndoorLoc layout's 520 columns WAP001..WAP520 plus any other BSSID heard, so the feature
// space is the full 520 x 22 = 11,440 even though some columns are never heard in training (a
// trained model's vocabulary keeps only the heard ones).
Vocabulary FullUjiVocabulary(const std::vector<LabelledScan>& scans) {
  std::set<std::string> bssids;
  for (int i = 1; i <= 520; ++i) {
    char name[8];
    std::snprintf(name, sizeof(name), "WAP%03d", i);
    bssids.insert(name);
  }
  const Vocabulary heard = VocabularyFromScans(scans);
  bssids.insert(heard.bssids().begin(), heard.bssids().end());
  return Vocabulary(std::vector<std::string>(bssids.begin(), bssids.end()));
}

FeatureSamples Encode(const std::vector<size_t>& which) {
  const auto& scans = UjiScans();
  FeatureEncoder encoder(FullUjiVocabulary(scans), BinOptions{-110.0, 5.0, 0});
  FeatureSamples out;
  out.num_features = static_cast<uint32_t>(encoder.num_features());
  std::vector<uint32_t> count(out.num_features, 0);
  for (size_t i : which) {
    auto scan = encoder.Encode(scans[i].readings);
    if (!scan.ok()) continue;
    out.samples.push_back(encoder.SetFeatures(*scan));
    for (uint32_t f : out.samples.back()) ++count[f];
  }
  for (uint32_t f = 0; f < out.num_features; ++f) {
    if (count[f] > 0 && count[f] < out.samples.size()) out.varying.push_back(f);
  }
  return out;
}

// The paper's environment set: one scan per DBSCAN cluster of positions.
const FeatureSamples& EnvironmentSet() {
  static const FeatureSamples set = Encode(SplitForTraining(UjiScans(), SplitOptions()).environment);
  return set;
}

// Every training scan as a sample: the largest Chow-Liu input the data set can give.
const FeatureSamples& AllScansSet() {
  static const FeatureSamples set = [] {
    std::vector<size_t> all(UjiScans().size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = i;
    return Encode(all);
  }();
  return set;
}

// The plain way: a dense sample x feature matrix and, for every pair, a pass over the samples
// counting co-occurrences, then the mutual information. Timed on the first `subset` varying
// features and extrapolated by pair count to all of them (the full pass would take minutes).
double NaivePairwiseSecondsExtrapolated(const FeatureSamples& set, uint32_t subset) {
  subset = std::min<uint32_t>(subset, static_cast<uint32_t>(set.varying.size()));
  const size_t n = set.samples.size();
  std::vector<int32_t> column(set.num_features, -1);
  for (uint32_t j = 0; j < subset; ++j) column[set.varying[j]] = static_cast<int32_t>(j);
  std::vector<uint8_t> dense(n * subset, 0);
  std::vector<double> count(subset, 0.0);
  for (size_t s = 0; s < n; ++s) {
    for (uint32_t f : set.samples[s]) {
      if (column[f] >= 0) dense[s * subset + column[f]] = 1, ++count[column[f]];
    }
  }
  const auto start = std::chrono::steady_clock::now();
  double total = 0.0;
  for (uint32_t a = 0; a < subset; ++a) {
    for (uint32_t b = a + 1; b < subset; ++b) {
      uint32_t n11 = 0;
      for (size_t s = 0; s < n; ++s) n11 += dense[s * subset + a] & dense[s * subset + b];
      total += MutualInformation(n11, count[a], count[b], static_cast<double>(n), 0.5);
    }
  }
  benchmark::DoNotOptimize(total);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double v = static_cast<double>(set.varying.size()), s = subset;
  return seconds * (v * (v - 1.0)) / (s * (s - 1.0));
}

void RunChowLiu(benchmark::State& state, const FeatureSamples& set) {
  double seconds = 0.0;
  size_t peak = 0;
  uint32_t edges = 0;
  for (auto _ : state) {
    PeakMemoryMeter meter;
    meter.Start();
    const auto start = std::chrono::steady_clock::now();
    auto tree = LearnChowLiuTree(set.samples, set.num_features, ChowLiuOptions());
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    peak = std::max(peak, meter.StopBytes());
    if (!tree.ok()) {
      state.SkipWithError(tree.status().ToString().c_str());
      return;
    }
    edges = tree->num_edges;
    benchmark::DoNotOptimize(tree->parent.data());
  }
  const double per_run = seconds / static_cast<double>(state.iterations());
  const double naive = NaivePairwiseSecondsExtrapolated(set, 400);
  state.counters["samples"] = static_cast<double>(set.samples.size());
  state.counters["features"] = set.num_features;
  state.counters["varying"] = static_cast<double>(set.varying.size());
  state.counters["edges"] = edges;
  state.counters["peak_MB"] = static_cast<double>(peak) / kMB;
  state.counters["naive_mi_s"] = naive;
  state.counters["x_vs_naive"] = naive / per_run;
}

void BM_ChowLiuEnvironmentSet(benchmark::State& state) { RunChowLiu(state, EnvironmentSet()); }
void BM_ChowLiuAllScans(benchmark::State& state) { RunChowLiu(state, AllScansSet()); }

// The whole protocol on every scan: encode, DBSCAN, split, Chow-Liu, place database, tables.
void BM_TrainFullModel(benchmark::State& state) {
  TrainOptions options;
  options.detector = DetectorParams{0.3135, 0.0004};
  options.bins.width_dbm = 5.0;
  size_t peak = 0, memory = 0;
  ModelInfo info;
  for (auto _ : state) {
    PeakMemoryMeter meter;
    meter.Start();
    auto model = SiteModel::Train(UjiScans(), options);
    peak = std::max(peak, meter.StopBytes());
    if (!model.ok()) {
      state.SkipWithError(model.status().ToString().c_str());
      return;
    }
    info = (*model)->info();
    memory = (*model)->MemoryBytes();
  }
  state.counters["scans"] = info.training_scans;
  state.counters["places"] = info.places;
  state.counters["features"] = info.features;
  state.counters["edges"] = info.tree_edges;
  state.counters["peak_MB"] = static_cast<double>(peak) / kMB;
  state.counters["model_MB"] = static_cast<double>(memory) / kMB;
}

// Loading is not part of any measurement.
void LoadData(const benchmark::State&) { UjiScans(); }

BENCHMARK(BM_ChowLiuEnvironmentSet)->Setup(LoadData)->Unit(benchmark::kMillisecond)->Iterations(5)->UseRealTime();
BENCHMARK(BM_ChowLiuAllScans)->Setup(LoadData)->Unit(benchmark::kMillisecond)->Iterations(2)->UseRealTime();
BENCHMARK(BM_TrainFullModel)->Setup(LoadData)->Unit(benchmark::kMillisecond)->Iterations(2)->UseRealTime();

}  // namespace
}  // namespace fabloc::bench

BENCHMARK_MAIN();
