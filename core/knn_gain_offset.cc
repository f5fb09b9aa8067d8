// The kNN answer at the scan's best RSSI shift; see knn_gain_offset.h.
#include "core/knn_gain_offset.h"

namespace fabloc {

StatusOr<KnnAnswer> LocalizeAtBestOffset(const KnnLocalizer& knn, const std::vector<Reading>& readings,
                                         double range_db) {
  StatusOr<KnnAnswer> best = knn.Localize(readings);
  if (!best.ok() || !(range_db > 0.0)) return best;
  // Per-thread, so that the shifted copies reuse their storage from query to query.
  thread_local std::vector<Reading> shifted;
  shifted = readings;
  for (double step : {-1.0, -0.5, 0.5, 1.0}) {
    for (size_t i = 0; i < readings.size(); ++i) shifted[i].rssi_dbm = readings[i].rssi_dbm + step * range_db;
    StatusOr<KnnAnswer> answer = knn.Localize(shifted);
    if (answer.ok() && answer->mean_distance < best->mean_distance) best = std::move(answer);
  }
  return best;
}

}  // namespace fabloc
