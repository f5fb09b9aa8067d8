// The fast inference engine (FAB-MAP 2.0 style). A query touches only the features it sets and their
// tree children; their effect on the places is grouped per access point, where a place's set bins
// are a prefix, so one prefix-sum table per touched access point scores every place that hears it.
// Same numbers as the reference engine up to floating-point summation order.
#include <vector>

#include "core/site_model_impl.h"

namespace fabloc {
namespace {

// Per-thread scratch, sized lazily to the largest model seen; stamps avoid clearing between queries.
struct Scratch {
  std::vector<uint32_t> feature_stamp;
  std::vector<uint32_t> ap_stamp;
  std::vector<uint8_t> query_level;
  std::vector<double> bin_delta;
  std::vector<uint32_t> touched;
  std::vector<uint32_t> touched_aps;
  std::vector<double> prefix;
  uint32_t generation = 0;
};

thread_local Scratch scratch;

}  // namespace

void FastLogLikelihoods(const SiteModel::Impl& model, const EncodedScan& query, std::vector<double>* out) {
  const uint32_t k = static_cast<uint32_t>(model.encoder.bins_per_ap());
  const uint32_t aps = static_cast<uint32_t>(model.encoder.vocabulary().size());
  const uint32_t m = aps * k;
  Scratch& s = scratch;
  if (s.feature_stamp.size() < m) s.feature_stamp.assign(m, 0), s.bin_delta.assign(m, 0.0);
  if (s.ap_stamp.size() < aps) s.ap_stamp.assign(aps, 0), s.query_level.assign(aps, 0);
  if (s.prefix.size() < k + 1) s.prefix.assign(k + 1, 0.0);
  if (++s.generation == 0) {
    std::fill(s.feature_stamp.begin(), s.feature_stamp.end(), 0);
    std::fill(s.ap_stamp.begin(), s.ap_stamp.end(), 0);
    s.generation = 1;
  }
  const uint32_t gen = s.generation;
  s.touched.clear();
  s.touched_aps.clear();

  auto touch = [&](uint32_t f) {
    if (s.feature_stamp[f] != gen) {
      s.feature_stamp[f] = gen;
      s.touched.push_back(f);
    }
  };
  for (const ApLevel& l : query.levels) {
    s.query_level[l.ap] = l.level;
    const uint32_t first = l.ap * k;
    for (uint32_t f = first; f < first + l.level; ++f) {
      touch(f);
      for (uint32_t c = model.child_offsets[f]; c < model.child_offsets[f + 1]; ++c) touch(model.children[c]);
    }
  }

  const LikelihoodTables& t = model.tables;
  double constant = t.empty_constant();
  for (uint32_t f : s.touched) {
    const uint32_t ap = f / k, bin = f % k;
    const int v = bin < s.query_level[ap] ? 1 : 0;
    const int32_t p = model.tree.parent[f];
    const int u = p >= 0 && (static_cast<uint32_t>(p) % k) < s.query_level[static_cast<uint32_t>(p) / k] ? 1 : 0;
    constant += t.query_delta(f, v, u);
    if (s.ap_stamp[ap] != gen) {
      s.ap_stamp[ap] = gen;
      s.touched_aps.push_back(ap);
      std::fill(s.bin_delta.begin() + ap * k, s.bin_delta.begin() + (ap + 1) * k, 0.0);
    }
    s.bin_delta[f] += t.place_delta(f, v, u);
  }

  const PlaceDatabase& db = model.places;
  out->assign(t.entry_base().begin(), t.entry_base().end());
  double* score = out->data();
  const uint32_t* entry = db.posting_entry();
  const uint8_t* level = db.posting_level();
  double* prefix = s.prefix.data();
  for (uint32_t ap : s.touched_aps) {
    prefix[0] = 0.0;
    for (uint32_t b = 0; b < k; ++b) prefix[b + 1] = prefix[b] + s.bin_delta[ap * k + b];
    const uint32_t end = db.posting_end(ap);
    for (uint32_t j = db.posting_begin(ap); j < end; ++j) score[entry[j]] += prefix[level[j]];
  }
  for (double& x : *out) x += constant;
  for (const ApLevel& l : query.levels) s.query_level[l.ap] = 0;
}

}  // namespace fabloc
