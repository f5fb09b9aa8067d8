// The benchmark data set and the peak-memory meter; see bench_support.h.
#include "bench/bench_support.h"

#include <malloc.h>
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>

#include "core/csv_dataset.h"
#include "core/site_model_impl.h"

namespace fabloc::bench {
namespace {

// A field of /proc/self/status ("VmRSS", "VmHWM") in bytes, or 0 when it cannot be read.
size_t ProcStatusBytes(const std::string& field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(field + ":", 0) == 0) return std::strtoull(line.c_str() + field.size() + 1, nullptr, 10) * 1024;
  }
  return 0;
}

size_t LifetimePeakBytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<size_t>(usage.ru_maxrss) * 1024;
}

}  // namespace

const std::vector<LabelledScan>& UjiScans() {
  static const std::vector<LabelledScan> scans = [] {
    const char* env = std::getenv("FABLOC_BENCH_DATA");
    const std::string path = env && *env ? env : FABLOC_BUNDLED_DATA;
    auto loaded = LoadUjiCsvFile(path);
    if (!loaded.ok()) {
      std::fprintf(stderr, "benchmark data: %s\n", loaded.status().ToString().c_str());
      std::exit(1);
    }
    return std::move(loaded).value();
  }();
  return scans;
}

const std::vector<LabelledScan>* QueryScans() {
  static const std::unique_ptr<const std::vector<LabelledScan>> scans =
      []() -> std::unique_ptr<const std::vector<LabelledScan>> {
    const char* path = std::getenv("FABLOC_BENCH_QUERIES");
    if (path == nullptr || *path == '\0') return nullptr;
    auto loaded = LoadUjiCsvFile(path);
    if (!loaded.ok()) {
      std::fprintf(stderr, "FABLOC_BENCH_QUERIES=%s: %s\n", path, loaded.status().ToString().c_str());
      std::exit(1);
    }
    return std::make_unique<const std::vector<LabelledScan>>(std::move(loaded).value());
  }();
  return scans.get();
}

void PeakMemoryMeter::Start() {
  malloc_trim(0);
  std::ofstream clear("/proc/self/clear_refs");
  clear << "5";
  clear.flush();
  reset_ok_ = static_cast<bool>(clear) && ProcStatusBytes("VmHWM") > 0;
  baseline_bytes_ = reset_ok_ ? ProcStatusBytes("VmRSS") : LifetimePeakBytes();
}

size_t PeakMemoryMeter::StopBytes() const {
  const size_t peak = reset_ok_ ? ProcStatusBytes("VmHWM") : LifetimePeakBytes();
  return peak > baseline_bytes_ ? peak - baseline_bytes_ : 0;
}

double Quantile(std::vector<double>& values, double q) {
  if (values.empty()) return 0.0;
  const size_t n = values.size();
  const size_t rank = q <= 0.0 ? 0 : std::min(n - 1, static_cast<size_t>(std::ceil(q * static_cast<double>(n))) - 1);
  std::nth_element(values.begin(), values.begin() + rank, values.end());
  return values[rank];
}

const SiteModel& BundledModel() {
  static const std::shared_ptr<const SiteModel> model = [] {
    TrainOptions options;
    options.detector = DetectorParams{0.3135, 0.0004};
    options.bins.width_dbm = 5.0;
    auto trained = SiteModel::Train(UjiScans(), options);
    if (!trained.ok()) {
      std::fprintf(stderr, "training the benchmark model: %s\n", trained.status().ToString().c_str());
      std::exit(1);
    }
    return *trained;
  }();
  return *model;
}

namespace {

// The model file FABLOC_BENCH_MODEL names, or the site trained as the server trains its default
// site (then stored there when the variable is set).
std::shared_ptr<const SiteModel> StoredOrTrainedServedModel() {
  const char* path = std::getenv("FABLOC_BENCH_MODEL");
  if (path != nullptr && *path != '\0' && std::ifstream(path).good()) {
    auto loaded = LoadModelFile(path);
    if (!loaded.ok()) {
      std::fprintf(stderr, "loading FABLOC_BENCH_MODEL=%s: %s\n", path, loaded.status().ToString().c_str());
      std::exit(1);
    }
    return *loaded;
  }
  TrainOptions options;  // as the server's default site: 5 dBm bins, everything tuned
  auto trained = SiteModel::Train(UjiScans(), options);
  if (!trained.ok()) {
    std::fprintf(stderr, "training the served model: %s\n", trained.status().ToString().c_str());
    std::exit(1);
  }
  if (path != nullptr && *path != '\0') {
    if (Status saved = SaveModelFile(**trained, path); !saved.ok()) {
      std::fprintf(stderr, "storing FABLOC_BENCH_MODEL=%s: %s\n", path, saved.ToString().c_str());
      std::exit(1);
    }
  }
  return *trained;
}

// `model` as FABLOC_BENCH_NO_RAW_KNN asks: unchanged, or (set to anything but "" or "0") a copy
// whose answer has no raw-RSSI kNN share, to measure the engine and its answer without the kNN
// pass that follows them.
std::shared_ptr<const SiteModel> WithRawKnnAsAsked(std::shared_ptr<const SiteModel> model) {
  const char* without = std::getenv("FABLOC_BENCH_NO_RAW_KNN");
  if (without == nullptr || *without == '\0' || std::string(without) == "0") return model;
  auto impl = std::make_shared<SiteModel::Impl>(model->impl());
  impl->answer.raw_knn_share = 0.0;
  impl->knn.reset();
  return std::make_shared<SiteModel>(std::move(impl));
}

}  // namespace

const SiteModel& ServedModel() {
  static const std::shared_ptr<const SiteModel> model = WithRawKnnAsAsked(StoredOrTrainedServedModel());
  return *model;
}

}  // namespace fabloc::bench
