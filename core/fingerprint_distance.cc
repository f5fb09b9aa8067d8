// Sorensen distances over the place database; see fingerprint_distance.h.
//
// With query q and place b (sums Sq, Sb), sum_i |q_i - b_i| = Sq + Sb + sum over the access points
// both hear of (|q_i - b_i| - q_i - b_i): the same inverted-index identity as the kNN baseline.
#include "core/fingerprint_distance.h"

#include <algorithm>
#include <cmath>

#include "core/knn.h"

namespace fabloc {

PlaceFingerprints::PlaceFingerprints(const PlaceDatabase& places, const BinOptions& bins) {
  const KnnOptions knn;
  const int k = bins.ResolvedCount();
  level_value_.assign(static_cast<size_t>(k) + 1, 0.0);
  for (int level = 1; level <= k; ++level) {
    const double middle = bins.lower_dbm + (level - 0.5) * bins.width_dbm;
    level_value_[static_cast<size_t>(level)] = PowedRssi(middle, knn.min_rssi_dbm, knn.beta);
  }
  place_sum_.assign(places.num_places(), 0.0);
  for (uint32_t p = 0; p < places.num_places(); ++p) {
    for (const ApLevel* l = places.levels_begin(p); l != places.levels_end(p); ++l) {
      place_sum_[p] += level_value_[l->level];
    }
  }
}

void PlaceFingerprints::Distances(const PlaceDatabase& places, const EncodedScan& query,
                                  std::vector<double>* out) const {
  const uint32_t n = places.num_places();
  out->assign(n, 0.0);
  double* overlap = out->data();
  const uint32_t* entry = places.posting_entry();
  const uint8_t* level = places.posting_level();
  double query_sum = 0.0;
  for (const ApLevel& l : query.levels) {
    const double q = level_value_[l.level];
    query_sum += q;
    const uint32_t end = places.posting_end(l.ap);
    for (uint32_t j = places.posting_begin(l.ap); j < end; ++j) {
      // Postings are sorted by entry, and the sample entries (never answered) come last.
      if (entry[j] >= n) break;
      const double b = level_value_[level[j]];
      overlap[entry[j]] += std::abs(q - b) - q - b;
    }
  }
  // Branch-free: a place sharing nothing has overlap 0 and so distance 1, even when both are empty.
  const double* place_sum = place_sum_.data();
  for (uint32_t p = 0; p < n; ++p) overlap[p] = 1.0 + overlap[p] / std::max(query_sum + place_sum[p], 1e-300);
}

size_t PlaceFingerprints::MemoryBytes() const {
  return (level_value_.capacity() + place_sum_.capacity()) * sizeof(double);
}

}  // namespace fabloc
