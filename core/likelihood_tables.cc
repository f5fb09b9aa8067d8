// The FAB-MAP observation model turned into per-feature tables; see likelihood_tables.h.
#include "core/likelihood_tables.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace fabloc {
namespace {

// p(z = v | e = s).
double Detect(const DetectorParams& d, int v, int s) {
  double p1 = s ? d.pzge : d.pzgne;
  return v ? p1 : 1.0 - p1;
}

double Of(double p_one, int v) { return v ? p_one : 1.0 - p_one; }

}  // namespace

double ObservationProbability(const ChowLiuTree& tree, const DetectorParams& detector, uint32_t i,
                              int v, int u, int x) {
  const double prior = tree.marginal[i];
  // p(e = 1 | L) from the place's own observation x, with the marginal as prior.
  const double on = Detect(detector, x, 1) * prior;
  const double off = Detect(detector, x, 0) * (1.0 - prior);
  const double e_on = on / (on + off);
  double result = 0.0;
  for (int s = 0; s < 2; ++s) {
    const double p_e = s ? e_on : 1.0 - e_on;
    double p_z;
    if (tree.parent[i] < 0) {
      p_z = Detect(detector, v, s);
    } else {
      const double cond_one = u ? tree.given_parent_on[i] : tree.given_parent_off[i];
      const double beta = Of(prior, 1 - v) * Detect(detector, v, s) * Of(cond_one, v);
      const double alpha = Of(prior, v) * Detect(detector, 1 - v, s) * Of(cond_one, 1 - v);
      p_z = beta / (alpha + beta);
    }
    result += p_z * p_e;
  }
  return result;
}

LikelihoodTables::LikelihoodTables(const ChowLiuTree& tree, const DetectorParams& detector,
                                   const PlaceDatabase& places, int bins_per_ap) {
  const size_t m = tree.num_features();
  terms_.resize(m * 8);
  deltas_.assign(m * 8, 0.0);
  std::vector<double> set_delta(m);
  for (uint32_t i = 0; i < m; ++i) {
    for (int v = 0; v < 2; ++v)
      for (int u = 0; u < 2; ++u)
        for (int x = 0; x < 2; ++x)
          terms_[i * 8 + v * 4 + u * 2 + x] = std::log(ObservationProbability(tree, detector, i, v, u, x));
    empty_constant_ += term(i, 0, 0, 0);
    set_delta[i] = term(i, 0, 0, 1) - term(i, 0, 0, 0);
    for (int v = 0; v < 2; ++v) {
      for (int u = 0; u < 2; ++u) {
        if (v == 0 && u == 0) continue;
        deltas_[i * 8 + v * 4 + u * 2] = term(i, v, u, 0) - term(i, 0, 0, 0);
        deltas_[i * 8 + v * 4 + u * 2 + 1] = (term(i, v, u, 1) - term(i, v, u, 0)) - set_delta[i];
      }
    }
  }
  entry_base_.assign(places.size(), 0.0);
  for (uint32_t e = 0; e < places.size(); ++e) {
    double base = 0.0;
    for (const ApLevel* l = places.levels_begin(e); l != places.levels_end(e); ++l) {
      const uint32_t first = l->ap * static_cast<uint32_t>(bins_per_ap);
      for (uint32_t b = 0; b < l->level; ++b) base += set_delta[first + b];
    }
    entry_base_[e] = base;
  }
  places_by_base_.resize(places.num_places());
  std::iota(places_by_base_.begin(), places_by_base_.end(), 0u);
  std::sort(places_by_base_.begin(), places_by_base_.end(), [&](uint32_t a, uint32_t b) {
    return entry_base_[a] > entry_base_[b] || (entry_base_[a] == entry_base_[b] && a < b);
  });
}

size_t LikelihoodTables::MemoryBytes() const {
  return (terms_.capacity() + deltas_.capacity() + entry_base_.capacity()) *
         sizeof(double) +
         places_by_base_.capacity() * sizeof(uint32_t);
}

}  // namespace fabloc
