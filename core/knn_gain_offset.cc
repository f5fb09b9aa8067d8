// The kNN answer at the scan's best RSSI shift; see knn_gain_offset.h.
#include "core/knn_gain_offset.h"

namespace fabloc {

StatusOr<KnnAnswer> LocalizeAtBestOffset(const KnnLocalizer& knn, const std::vector<Reading>& readings,
                                         double range_db) {
  if (!(range_db > 0.0)) return knn.Localize(readings);
  const double shifts[] = {0.0, -1.0 * range_db, -0.5 * range_db, 0.5 * range_db, 1.0 * range_db};
  return knn.LocalizeAtBestShift(readings, shifts);
}

}  // namespace fabloc
