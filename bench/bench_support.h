// Shared pieces of the benchmark programs: the bundled UJIIndoorLoc data, loaded once, and a meter
// of the peak resident memory a step adds.
//
// Benchmarks are standalone programs (Google Benchmark) and never run in the test suite: speed is
// measured here, not asserted in tests. The data path defaults to the bundled training file and can
// be overridden with the FABLOC_BENCH_DATA environment variable.
#pragma once

#include <cstddef>
#include <vector>

#include "core/scan.h"
#include "core/site_model.h"

namespace fabloc::bench {

// Every scan of the benchmark data set, loaded on first use. Aborts with a message when the file
// cannot be read: a benchmark without its data has nothing to measure.
const std::vector<LabelledScan>& UjiScans();

// The benchmark's queries from FABLOC_BENCH_QUERIES, a CSV file in the UJIIndoorLoc layout (plain or
// gzip), e.g. the held-out scans of the site FABLOC_BENCH_MODEL names, loaded on first use; null
// when the variable is not set. Aborts with a message when the file cannot be read.
const std::vector<LabelledScan>* QueryScans();

// The site trained once on UjiScans() with the paper's detector (PzGe 0.3135, PzGne 0.0004) and
// 5 dBm bins, no tuning; exits the program if training fails.
const SiteModel& BundledModel();

// The model the server serves for its default site: the model file named by FABLOC_BENCH_MODEL
// when that file exists (e.g. a site's stored version, DIR/<site>/<version>.fabloc), else trained on
// UjiScans() the way the server trains its default site (detector and answer tuned on held-out
// users), then stored at FABLOC_BENCH_MODEL when that is set, so the next run loads it. With
// FABLOC_BENCH_NO_RAW_KNN=1, that model without its raw-RSSI kNN share (knn_position.h), to measure
// the engine and its answer alone. Exits the program on failure.
const SiteModel& ServedModel();

// Peak resident memory added by a step: Start() returns freed heap to the system and resets the
// kernel's high-water mark (/proc/self/clear_refs), Stop() reads it back. When the reset is not
// permitted, falls back to getrusage's lifetime peak, which under-reports a step that does not set
// a new process-wide record. Not thread-safe; measures the whole process.
class PeakMemoryMeter {
 public:
  void Start();
  // Bytes by which the peak exceeded the resident size at Start().
  size_t StopBytes() const;

 private:
  size_t baseline_bytes_ = 0;
  bool reset_ok_ = false;
};

// The q-quantile (0..1, nearest rank) of `values`; 0 when empty. Reorders `values`.
double Quantile(std::vector<double>& values, double q);

}  // namespace fabloc::bench
