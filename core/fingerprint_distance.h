// Fingerprint distances from a query to every known place, computed inside the engine.
//
// The field's kNN baseline (knn.h) compares scans by Sorensen (Bray-Curtis) distance on "powed"
// RSSI. The posterior answer (answer.h) weighs that evidence together with FAB-MAP's likelihood, so
// the engine computes the same distance against its own place database: each thermometer level
// stands for the RSSI at the middle of its bin. A query only visits the postings of the access
// points it hears; a place that shares none of them is at distance exactly 1.
#pragma once

#include <cstdint>
#include <vector>

#include "core/features.h"
#include "core/place_database.h"

namespace fabloc {

// The places that share at least one access point with a query, in increasing order, with their
// distances. Every other place is at distance exactly 1 (Sorensen over disjoint supports).
struct FingerprintMatches {
  std::vector<uint32_t> places;
  std::vector<double> distances;

  // The distance to the nearest place: the smallest match's, 1 when no place shares an access point.
  double Nearest() const;
};

class PlaceFingerprints {
 public:
  PlaceFingerprints() = default;
  PlaceFingerprints(const PlaceDatabase& places, const BinOptions& bins);

  // Sorensen distance in [0, 1] from `query` to each place (entries [0, num_places)), into `out`.
  void Distances(const PlaceDatabase& places, const EncodedScan& query, std::vector<double>* out) const;
  // The same distances, only for the places sharing an access point with `query`. Bit for bit the
  // values Distances gives them. Uses query scratch (core/query_scratch.h); thread-safe.
  void Matches(const PlaceDatabase& places, const EncodedScan& query, FingerprintMatches* out) const;

  // The pieces of Matches, for the engine's pass that sums these distances together with the
  // likelihoods (fast_engine.cc): the overlap a place gains from one query level for each of its own
  // levels (term[0, levels()), negative for every heard level), the query's own sum, and the
  // distances from the summed overlaps. Summed over the query's levels in its order, from 0, these
  // give Matches' values bit for bit.
  size_t levels() const { return level_value_.size(); }
  void OverlapTerms(uint8_t query_level, double* term) const;
  double QuerySum(const EncodedScan& query) const;
  // distance[i] of place visited[i] from its summed overlap[i], for i in [0, count).
  void FinishDistances(double query_sum, const uint32_t* visited, const double* overlap, size_t count,
                       double* distance) const;

  size_t MemoryBytes() const;

 private:
  std::vector<double> level_value_;  // powed RSSI of a level's bin middle; [0] = not heard = 0
  std::vector<double> place_sum_;    // sum of a place's powed values
};

}  // namespace fabloc
