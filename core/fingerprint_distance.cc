// Sorensen distances over the place database; see fingerprint_distance.h.
//
// With query q and place b (sums Sq, Sb), sum_i |q_i - b_i| = Sq + Sb + sum over the access points
// both hear of (|q_i - b_i| - q_i - b_i): the same inverted-index identity as the kNN baseline.
#include "core/fingerprint_distance.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/knn.h"
#include "core/query_scratch.h"

namespace fabloc {

double FingerprintMatches::Nearest() const {
  double nearest = 1.0;
  for (double d : distances) nearest = std::min(nearest, d);
  return nearest;
}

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

void PlaceFingerprints::OverlapTerms(uint8_t query_level, double* term) const {
  const double q = level_value_[query_level];
  for (size_t b = 0; b < level_value_.size(); ++b) term[b] = std::abs(q - level_value_[b]) - q - level_value_[b];
}

double PlaceFingerprints::QuerySum(const EncodedScan& query) const {
  double sum = 0.0;
  for (const ApLevel& l : query.levels) sum += level_value_[l.level];
  return sum;
}

void PlaceFingerprints::FinishDistances(double query_sum, const uint32_t* visited, const double* overlap,
                                        size_t count, double* distance) const {
  // Divisions dominate here: two per instruction where the target has them (IEEE division is
  // exact-rounded either way, so the values are the same).
  const double* place_sum = place_sum_.data();
  size_t i = 0;
#if defined(__SSE2__)
  const __m128d one = _mm_set1_pd(1.0), tiny = _mm_set1_pd(1e-300), qs = _mm_set1_pd(query_sum);
  for (; i + 2 <= count; i += 2) {
    // max(tiny, x) is x < tiny ? tiny : x, as std::max(x, tiny).
    const __m128d sum = _mm_max_pd(tiny, _mm_add_pd(qs, _mm_set_pd(place_sum[visited[i + 1]], place_sum[visited[i]])));
    _mm_storeu_pd(distance + i, _mm_add_pd(one, _mm_div_pd(_mm_loadu_pd(overlap + i), sum)));
  }
#endif
  for (; i < count; ++i) distance[i] = 1.0 + overlap[i] / std::max(query_sum + place_sum[visited[i]], 1e-300);
}

void PlaceFingerprints::Matches(const PlaceDatabase& places, const EncodedScan& query,
                                FingerprintMatches* out) const {
  const uint32_t n = places.num_places();
  // Query scratch, all zero between calls: each call clears what it touched.
  struct Scratch {
    std::vector<double> overlap;
    std::vector<uint8_t> touched;  // a plain store per posting: bits would chain on one word
    std::vector<double> term;      // the overlap term of each place level, for one query level
    std::vector<double> visited_overlap;
  };
  static const QueryScratch<Scratch> scratch;
  auto& [overlap, touched, term, visited_overlap] = scratch.Get();
  if (overlap.size() < n) overlap.assign(n, 0.0), touched.assign((n + 7) / 8 * 8, 0);
  term.resize(levels());
  // Raw pointers: through the vectors, every byte stored to `touched` could alias their insides.
  const uint32_t* entry = places.posting_entry();
  const uint8_t* level = places.posting_level();
  double* sum_diff = overlap.data();
  uint8_t* seen = touched.data();
  double* level_term = term.data();
  for (const ApLevel& l : query.levels) {
    OverlapTerms(l.level, level_term);
    const uint32_t end = places.posting_end(l.ap);
    for (uint32_t j = places.posting_begin(l.ap); j < end; ++j) {
      // Postings are sorted by entry, and the sample entries (never answered) come last.
      const uint32_t e = entry[j];
      if (e >= n) break;
      sum_diff[e] += level_term[level[j]];
      seen[e] = 1;
    }
  }
  out->places.clear();
  visited_overlap.clear();
  for (uint32_t w = 0; w < n; w += 8) {
    uint64_t bytes;
    std::memcpy(&bytes, seen + w, sizeof(bytes));
    if (bytes == 0) continue;
    for (uint32_t p = w; p < w + 8; ++p) {
      if (!seen[p]) continue;
      out->places.push_back(p);
      visited_overlap.push_back(sum_diff[p]);
      seen[p] = 0;
      sum_diff[p] = 0.0;
    }
  }
  out->distances.resize(out->places.size());
  FinishDistances(QuerySum(query), out->places.data(), visited_overlap.data(), out->places.size(),
                  out->distances.data());
}

void PlaceFingerprints::Distances(const PlaceDatabase& places, const EncodedScan& query,
                                  std::vector<double>* out) const {
  static const QueryScratch<FingerprintMatches> scratch;
  FingerprintMatches& matches = scratch.Get();
  Matches(places, query, &matches);
  out->assign(places.num_places(), 1.0);
  for (size_t i = 0; i < matches.places.size(); ++i) (*out)[matches.places[i]] = matches.distances[i];
}

size_t PlaceFingerprints::MemoryBytes() const {
  return (level_value_.capacity() + place_sum_.capacity()) * sizeof(double);
}

}  // namespace fabloc
