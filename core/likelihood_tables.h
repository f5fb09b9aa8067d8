// FAB-MAP's per-feature observation terms for one detector setting, and what the fast engine
// precomputes from them.
//
// For feature i, observed value v, tree-parent value u and the place's own observed value x, term(i,
// v, u, x) = log p(z_i = v | z_parent = u, L) with the place model p(e_i | L) built from x
// (docs: fabmap-model.md). log p(Z | L) is the sum of the terms over every feature. Because a place is
// a single scan, that sum splits into a query constant plus, for each feature the place sets, a
// number that depends only on (v, u): FAB-MAP 2.0's inverted index.
#pragma once

#include <cstdint>
#include <vector>

#include "core/chow_liu.h"
#include "core/place_database.h"
#include "core/site_model.h"

namespace fabloc {

class LikelihoodTables {
 public:
  LikelihoodTables() = default;
  LikelihoodTables(const ChowLiuTree& tree, const DetectorParams& detector, const PlaceDatabase& places,
                   int bins_per_ap);

  // log p(z_i = v | z_parent = u, place observed x); u is ignored for roots.
  double term(uint32_t i, int v, int u, int x) const { return terms_[i * 8 + v * 4 + u * 2 + x]; }

  // Sum over every feature of term(i, 0, 0, 0): the log-likelihood of an empty query at a place
  // that sets nothing.
  double empty_constant() const { return empty_constant_; }
  // For a place entry e: the sum over the features it sets of term(i,0,0,1) - term(i,0,0,0).
  const std::vector<double>& entry_base() const { return entry_base_; }
  // The places [0, num_places) ordered by entry_base, largest first (ties: the smaller place). A
  // place no query posting touches has log-likelihood entry_base + the query constant, so this order
  // lets an answer reach the untouched places it needs, heaviest first, without a pass over all.
  const std::vector<uint32_t>& places_by_base() const { return places_by_base_; }
  // For a touched feature (v, u) != (0, 0): the query-constant change, and the change for places
  // that set the feature.
  double query_delta(uint32_t i, int v, int u) const { return deltas_[i * 8 + v * 4 + u * 2]; }
  double place_delta(uint32_t i, int v, int u) const { return deltas_[i * 8 + v * 4 + u * 2 + 1]; }

  size_t MemoryBytes() const;

 private:
  std::vector<double> terms_;
  // (query delta, place delta) side by side per (i, v, u): a query reads both, at one cache line.
  std::vector<double> deltas_;
  std::vector<double> entry_base_;
  std::vector<uint32_t> places_by_base_;
  double empty_constant_ = 0.0;
};

// One feature's observation probability p(z = v | z_parent = u, L), straight from the model's
// definition (not in logs). parent < 0 means a root. Exposed for tests and the table builder.
double ObservationProbability(const ChowLiuTree& tree, const DetectorParams& detector, uint32_t i,
                              int v, int u, int x);

}  // namespace fabloc
