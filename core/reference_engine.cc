// The reference inference engine: log p(Z | L) summed over every feature of every place, exactly as
// the model defines it. Slow by design; the fast engine is tested against it.
#include <vector>

#include "core/site_model_impl.h"

namespace fabloc {

void ReferenceLogLikelihoods(const SiteModel::Impl& model, const EncodedScan& query, std::vector<double>* out) {
  const uint32_t k = static_cast<uint32_t>(model.encoder.bins_per_ap());
  const uint32_t aps = static_cast<uint32_t>(model.encoder.vocabulary().size());
  const uint32_t m = aps * k;
  std::vector<uint8_t> query_level(aps, 0);
  for (const ApLevel& l : query.levels) query_level[l.ap] = l.level;
  auto bit = [&](uint32_t f) { return (f % k) < query_level[f / k] ? 1 : 0; };
  std::vector<uint8_t> v(m), u(m);
  for (uint32_t f = 0; f < m; ++f) {
    v[f] = static_cast<uint8_t>(bit(f));
    const int32_t p = model.tree.parent[f];
    u[f] = static_cast<uint8_t>(p >= 0 ? bit(static_cast<uint32_t>(p)) : 0);
  }
  const PlaceDatabase& db = model.places;
  out->assign(db.size(), 0.0);
  std::vector<uint8_t> place_level(aps, 0);
  for (uint32_t e = 0; e < db.size(); ++e) {
    for (const ApLevel* l = db.levels_begin(e); l != db.levels_end(e); ++l) place_level[l->ap] = l->level;
    double sum = 0.0;
    for (uint32_t f = 0; f < m; ++f) {
      const int x = (f % k) < place_level[f / k] ? 1 : 0;
      sum += model.tables.term(f, v[f], u[f], x);
    }
    for (const ApLevel* l = db.levels_begin(e); l != db.levels_end(e); ++l) place_level[l->ap] = 0;
    (*out)[e] = sum;
  }
}

}  // namespace fabloc
