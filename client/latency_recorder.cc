// LatencyRecorder: per-worker sample lists, merged and sorted once at the end of a run.
#include "client/latency_recorder.h"

#include <algorithm>

namespace fabloc::cli {

void LatencyRecorder::RecordError(const Status& status) {
  ++errors_by_code_[StatusCodeName(status.code())];
  if (first_error_.empty()) first_error_ = status.ToString();
}

LatencySummary LatencyRecorder::Summarize(const std::vector<LatencyRecorder>& recorders) {
  LatencySummary summary;
  std::vector<int64_t> all;
  for (const LatencyRecorder& r : recorders) {
    all.insert(all.end(), r.latencies_ns_.begin(), r.latencies_ns_.end());
    for (const auto& [code, count] : r.errors_by_code_) {
      summary.errors_by_code[code] += count;
      summary.errors += count;
    }
    if (summary.first_error.empty()) summary.first_error = r.first_error_;
  }
  summary.ok = all.size();
  if (all.empty()) return summary;
  std::sort(all.begin(), all.end());
  auto at = [&all](double q) {
    size_t rank = static_cast<size_t>(q * all.size() + 0.999999);
    rank = std::clamp<size_t>(rank, 1, all.size());
    return all[rank - 1] / 1e6;
  };
  double sum = 0;
  for (int64_t v : all) sum += v;
  summary.mean_ms = sum / all.size() / 1e6;
  summary.p50_ms = at(0.50);
  summary.p90_ms = at(0.90);
  summary.p99_ms = at(0.99);
  summary.p999_ms = at(0.999);
  summary.max_ms = all.back() / 1e6;
  return summary;
}

}  // namespace fabloc::cli
