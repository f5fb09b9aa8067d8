// A query's place log-likelihoods in sparse form: what the fast engine gives the default answer so
// that neither has to pass over every place of the site (their work grows with the places the query
// touches, not with the site).
//
// The engine's postings touch the places that share an access point with the query (the fingerprint
// matches) and, through the Chow-Liu tree's children of the query's features, a few others. Every
// place it does not touch has log-likelihood exactly base[p] + constant (likelihood_tables.h:
// entry_base and the query constant), and `by_base` lists the places by base, largest first, so an
// answer reaches the untouched places it needs in the order of their likelihood and stops at the
// first one too light to matter.
#pragma once

#include <cstdint>
#include <vector>

#include "core/fingerprint_distance.h"
#include "core/places_by_area.h"

namespace fabloc {

struct SparseLikelihoods {
  FingerprintMatches matched;      // the places sharing an access point with the query, increasing
  std::vector<double> matched_ll;  // log-likelihood of matched.places[i]
  std::vector<uint32_t> others;    // the other touched places, increasing
  std::vector<double> others_ll;
  const double* base = nullptr;       // per place (LikelihoodTables::entry_base)
  // sums[2p] + constant is touched place p's log-likelihood; sums[2p + 1] its fingerprint overlap,
  // nonzero exactly for the matched places (stale for untouched places, but readable).
  const double* sums = nullptr;
  const PlacesByArea* areas = nullptr;
  const uint32_t* by_base = nullptr;  // every place, largest base first (LikelihoodTables::places_by_base)
  double constant = 0.0;
  uint32_t num_places = 0;
  // Marks the touched places (matched or others): stamp[p] == generation. Query scratch
  // (core/query_scratch.h), valid until the next query that uses the same scratch set.
  const uint32_t* stamp = nullptr;
  uint32_t generation = 0;

  bool touched(uint32_t p) const { return stamp[p] == generation; }
  // The log-likelihood of a place the engine did not touch, and of any place.
  double untouched_ll(uint32_t p) const { return base[p] + constant; }
  double ll(uint32_t p) const { return (touched(p) ? sums[2 * static_cast<size_t>(p)] : base[p]) + constant; }
};

}  // namespace fabloc
