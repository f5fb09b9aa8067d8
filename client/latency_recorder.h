// LatencyRecorder: the latencies and error codes of one load-generator worker, and their merge
// into the figures `fabloc bench` prints (count, percentiles, errors by code).
//
// Each worker owns one recorder and appends to it without locking; the results are merged once
// every worker has stopped. Not thread-safe.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/status.h"

namespace fabloc::cli {

struct LatencySummary {
  uint64_t ok = 0;
  uint64_t errors = 0;
  std::map<std::string, uint64_t> errors_by_code;  // "UNAVAILABLE" -> count
  std::string first_error;                         // the first error's full text, if any
  // Over successful requests, in milliseconds (0 when there were none).
  double mean_ms = 0, p50_ms = 0, p90_ms = 0, p99_ms = 0, p999_ms = 0, max_ms = 0;
};

class LatencyRecorder {
 public:
  void RecordOk(std::chrono::nanoseconds latency) { latencies_ns_.push_back(latency.count()); }
  void RecordError(const Status& status);

  // Merges `recorders` into one summary. Percentiles are nearest-rank over every sample.
  static LatencySummary Summarize(const std::vector<LatencyRecorder>& recorders);

 private:
  std::vector<int64_t> latencies_ns_;
  std::map<std::string, uint64_t> errors_by_code_;
  std::string first_error_;
};

}  // namespace fabloc::cli
