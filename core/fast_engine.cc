// The fast inference engine (FAB-MAP 2.0 style). A query touches only the features it sets and their
// tree children; their effect on the places is grouped per access point, where a place's set bins
// are a prefix, so one prefix-sum table per touched access point scores every place that hears it.
// Same numbers as the reference engine up to floating-point summation order.
//
// The posterior answer also needs the fingerprint distance of every place sharing an access point
// with the query (fingerprint_distance.h), a sum over the same postings of the access points the
// query hears: those are summed in the same pass, each place's likelihood and overlap side by side.
#include <algorithm>
#include <bit>
#include <cstdint>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/query_scratch.h"
#include "core/site_model_impl.h"
#include "core/sparse_likelihoods.h"

namespace fabloc {
namespace {

// Query scratch (core/query_scratch.h), sized lazily to the largest model seen; stamps avoid clearing
// between queries.
struct Scratch {
  std::vector<uint32_t> feature_stamp;
  std::vector<uint32_t> ap_stamp;
  std::vector<uint8_t> query_level;
  std::vector<double> bin_delta;
  std::vector<uint32_t> touched;
  std::vector<uint32_t> touched_aps;  // the query's own access points first, in its order
  std::vector<double> prefix;
  std::vector<double> overlap_term;
  std::vector<double> pair;            // (likelihood, overlap) per place
  std::vector<double> level_pair;      // (prefix, overlap term) per place level, for one heard access point
  std::vector<uint32_t> visited;       // places with an overlap, and their overlaps
  std::vector<double> visited_overlap;
  std::vector<uint32_t> other_place;   // the sparse pass's touched places without an overlap
  std::vector<double> other_ll;
  // The sparse pass's touched places: stamps, the list in increasing order, and a bitmap with a
  // summary word per 64 words (zero between queries).
  std::vector<uint32_t> place_stamp;
  std::vector<uint32_t> first_touch;
  std::vector<uint64_t> touched_bits;
  std::vector<uint64_t> touched_words;
  uint32_t generation = 0;
};

const QueryScratch<Scratch> scratch;

// at[0] += add[0], at[1] += add[1]: both sums in one add.
inline void AddPair(double* at, const double* add) {
#if defined(__SSE2__)
  _mm_storeu_pd(at, _mm_add_pd(_mm_loadu_pd(at), _mm_loadu_pd(add)));
#else
  at[0] += add[0];
  at[1] += add[1];
#endif
}

// pair[2p] += add[0], pair[2p + 1] += add[1] for the places p of [place, end), which are distinct:
// one level run of a heard access point (AccessPointPlaces::runs), whose places all gain the same
// (likelihood, overlap) pair. Unrolled: each add is a load of the place, a load, an add and a store
// of its sums, so the loop's own count and branch would be a large share of the instructions.
void AddRunPairs(const uint32_t* place, const uint32_t* end, const double* add, double* pair) {
#if defined(__SSE2__)
  const __m128d both = _mm_loadu_pd(add);
  for (; place + 4 <= end; place += 4) {
    double* at0 = pair + 2 * static_cast<size_t>(place[0]);
    double* at1 = pair + 2 * static_cast<size_t>(place[1]);
    double* at2 = pair + 2 * static_cast<size_t>(place[2]);
    double* at3 = pair + 2 * static_cast<size_t>(place[3]);
    _mm_storeu_pd(at0, _mm_add_pd(_mm_loadu_pd(at0), both));
    _mm_storeu_pd(at1, _mm_add_pd(_mm_loadu_pd(at1), both));
    _mm_storeu_pd(at2, _mm_add_pd(_mm_loadu_pd(at2), both));
    _mm_storeu_pd(at3, _mm_add_pd(_mm_loadu_pd(at3), both));
  }
#endif
  for (; place < end; ++place) AddPair(pair + 2 * static_cast<size_t>(*place), add);
}

// pair[2p] += add for the places p of [place, end): one level run of a touched access point the
// query does not hear, which adds to the likelihood alone.
void AddRunLikelihoods(const uint32_t* place, const uint32_t* end, double add, double* pair) {
  for (; place + 4 <= end; place += 4) {
    pair[2 * static_cast<size_t>(place[0])] += add;
    pair[2 * static_cast<size_t>(place[1])] += add;
    pair[2 * static_cast<size_t>(place[2])] += add;
    pair[2 * static_cast<size_t>(place[3])] += add;
  }
  for (; place < end; ++place) pair[2 * static_cast<size_t>(*place)] += add;
}

// pair[2e] = base[e], pair[2e + 1] = 0 for e in [0, n).
void StartPairs(const double* base, uint32_t n, double* pair) {
  uint32_t e = 0;
#if defined(__SSE2__)
  const __m128d zero = _mm_setzero_pd();
  for (; e + 2 <= n; e += 2) {
    const __m128d b = _mm_loadu_pd(base + e);
    _mm_storeu_pd(pair + 2 * e, _mm_unpacklo_pd(b, zero));
    _mm_storeu_pd(pair + 2 * e + 2, _mm_unpackhi_pd(b, zero));
  }
#endif
  for (; e < n; ++e) pair[2 * e] = base[e], pair[2 * e + 1] = 0.0;
}

// score[e] = pair[2e] + constant for e in [0, n), and the places with a nonzero overlap pair[2e + 1]
// into visited/visited_overlap (in increasing order; both sized n), their count returned. The places
// a query shares access points with come in runs (a building's, a floor's), so runs of zeros are
// skipped four at a time.
size_t FinishPairs(const double* pair, uint32_t n, double constant, double* score, uint32_t* visited,
                   double* visited_overlap) {
  size_t count = 0;
  uint32_t e = 0;
#if defined(__SSE2__)
  const __m128d zero = _mm_setzero_pd(), c = _mm_set1_pd(constant);
  for (; e + 4 <= n; e += 4) {
    const __m128d p0 = _mm_loadu_pd(pair + 2 * e), p1 = _mm_loadu_pd(pair + 2 * e + 2);
    const __m128d p2 = _mm_loadu_pd(pair + 2 * e + 4), p3 = _mm_loadu_pd(pair + 2 * e + 6);
    _mm_storeu_pd(score + e, _mm_add_pd(_mm_unpacklo_pd(p0, p1), c));
    _mm_storeu_pd(score + e + 2, _mm_add_pd(_mm_unpacklo_pd(p2, p3), c));
    const __m128d o01 = _mm_unpackhi_pd(p0, p1), o23 = _mm_unpackhi_pd(p2, p3);
    if (_mm_movemask_pd(_mm_or_pd(_mm_cmpneq_pd(o01, zero), _mm_cmpneq_pd(o23, zero))) == 0) continue;
    for (uint32_t i = e; i < e + 4; ++i) {
      const double overlap = pair[2 * i + 1];
      visited[count] = i;
      visited_overlap[count] = overlap;
      count += overlap != 0.0 ? 1 : 0;
    }
  }
#endif
  for (; e < n; ++e) {
    score[e] = pair[2 * e] + constant;
    const double overlap = pair[2 * e + 1];
    visited[count] = e;
    visited_overlap[count] = overlap;
    count += overlap != 0.0 ? 1 : 0;
  }
  return count;
}

// Touches the query's features and their tree children: fills s.touched_aps (the query's own access
// points first, `*heard` of them), the per-bin deltas of each touched access point and
// s.query_level; returns the query constant (likelihood_tables.h).
double PrepareQuery(const SiteModel::Impl& model, const EncodedScan& query, Scratch& s, size_t* heard) {
  const uint32_t k = static_cast<uint32_t>(model.encoder.bins_per_ap());
  const uint32_t aps = static_cast<uint32_t>(model.encoder.vocabulary().size());
  const uint32_t m = aps * k;
  if (s.feature_stamp.size() < m) s.feature_stamp.assign(m, 0), s.bin_delta.assign(m, 0.0);
  if (s.ap_stamp.size() < aps) s.ap_stamp.assign(aps, 0), s.query_level.assign(aps, 0);
  if (s.prefix.size() < k + 1) s.prefix.assign(k + 1, 0.0);
  if (++s.generation == 0) {
    std::fill(s.feature_stamp.begin(), s.feature_stamp.end(), 0);
    std::fill(s.ap_stamp.begin(), s.ap_stamp.end(), 0);
    std::fill(s.place_stamp.begin(), s.place_stamp.end(), 0);
    s.generation = 1;
  }
  const uint32_t gen = s.generation;
  s.touched.clear();
  s.touched_aps.clear();

  auto touch_ap = [&](uint32_t ap) {
    if (s.ap_stamp[ap] != gen) {
      s.ap_stamp[ap] = gen;
      s.touched_aps.push_back(ap);
      std::fill(s.bin_delta.begin() + ap * k, s.bin_delta.begin() + (ap + 1) * k, 0.0);
    }
  };
  auto touch = [&](uint32_t f) {
    if (s.feature_stamp[f] != gen) {
      s.feature_stamp[f] = gen;
      s.touched.push_back(f);
    }
  };
  for (const ApLevel& l : query.levels) {
    s.query_level[l.ap] = l.level;
    touch_ap(l.ap);
  }
  *heard = s.touched_aps.size();
  for (const ApLevel& l : query.levels) {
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
    touch_ap(ap);
    s.bin_delta[f] += t.place_delta(f, v, u);
  }
  return constant;
}

// prefix[b] = the sum of the first b bin deltas of `ap` (a place at level b gains prefix[b]).
void FillPrefix(const Scratch& s, uint32_t ap, uint32_t k, double* prefix) {
  prefix[0] = 0.0;
  for (uint32_t b = 0; b < k; ++b) prefix[b + 1] = prefix[b] + s.bin_delta[ap * k + b];
}

// (prefix, overlap term) per place level of a heard access point at `query_level`: one add sums both.
void FillLevelPairs(const SiteModel::Impl& model, uint8_t query_level, const double* prefix, uint32_t k,
                    Scratch& s) {
  s.level_pair.resize(2 * static_cast<size_t>(model.fingerprints.levels()));
  s.overlap_term.resize(model.fingerprints.levels());
  model.fingerprints.OverlapTerms(query_level, s.overlap_term.data());
  for (size_t b = 0; b < s.overlap_term.size(); ++b) {
    s.level_pair[2 * b] = b <= k ? prefix[b] : 0.0;  // levels above the bins (none in a valid model) add nothing
    s.level_pair[2 * b + 1] = s.overlap_term[b];
  }
}

// Adds touched access point `ap`'s place postings to the (likelihood, overlap) sums `pair`: both
// for a heard access point, the likelihood alone for another, a level run at a time (each place is
// in one run of the access point, so it gains what its posting would). Leaves the ap's prefix in
// s.prefix.
void AddPlacePostings(const SiteModel::Impl& model, uint32_t ap, bool heard, Scratch& s, double* pair) {
  const uint32_t k = static_cast<uint32_t>(model.encoder.bins_per_ap());
  double* prefix = s.prefix.data();
  FillPrefix(s, ap, k, prefix);
  const AccessPointPlaces::LevelRun* runs = model.ap_places.runs();
  const uint32_t* places = model.ap_places.run_places();
  const uint32_t first = model.ap_places.runs_begin(ap), last = model.ap_places.runs_end(ap);
  if (heard) {
    FillLevelPairs(model, s.query_level[ap], prefix, k, s);
    for (uint32_t r = first; r < last; ++r) {
      AddRunPairs(places + runs[r].begin, places + runs[r].end, s.level_pair.data() + 2 * size_t{runs[r].level}, pair);
    }
  } else {
    for (uint32_t r = first; r < last; ++r) {
      AddRunLikelihoods(places + runs[r].begin, places + runs[r].end, prefix[runs[r].level], pair);
    }
  }
}

}  // namespace

void FastLogLikelihoods(const SiteModel::Impl& model, const EncodedScan& query, std::vector<double>* out,
                        FingerprintMatches* matches) {
  Scratch& s = scratch.Get();
  size_t heard = 0;
  const double constant = PrepareQuery(model, query, s, &heard);
  const uint32_t k = static_cast<uint32_t>(model.encoder.bins_per_ap());
  const PlaceDatabase& db = model.places;
  const uint32_t* entry = db.posting_entry();
  const uint8_t* level = db.posting_level();
  double* prefix = s.prefix.data();
  const std::vector<double>& base = model.tables.entry_base();
  const uint32_t entries = static_cast<uint32_t>(base.size());
  const uint32_t n = db.num_places();
  if (!matches) {
    out->assign(base.begin(), base.end());
    double* score = out->data();
    for (uint32_t ap : s.touched_aps) {
      FillPrefix(s, ap, k, prefix);
      const uint32_t end = db.posting_end(ap);
      for (uint32_t j = db.posting_begin(ap); j < end; ++j) score[entry[j]] += prefix[level[j]];
    }
    for (double& x : *out) x += constant;
  } else {
    // A place's likelihood and overlap side by side: one add and one store per posting sums both.
    // The samples' likelihoods go straight to `out`.
    out->resize(entries);
    double* score = out->data();
    std::copy(base.begin() + n, base.end(), score + n);
    s.pair.resize(2 * static_cast<size_t>(n));
    if (s.visited.size() < n) s.visited.resize(n), s.visited_overlap.resize(n);
    double* pair = s.pair.data();
    StartPairs(base.data(), n, pair);
    for (size_t a = 0; a < s.touched_aps.size(); ++a) {
      const uint32_t ap = s.touched_aps[a];
      AddPlacePostings(model, ap, a < heard, s, pair);
      // Then the samples' postings (the places' come first), with the same prefix.
      const uint32_t end = db.posting_end(ap);
      for (uint32_t j = db.posting_places_end(ap); j < end; ++j) score[entry[j]] += prefix[level[j]];
    }
    for (uint32_t e = n; e < entries; ++e) score[e] += constant;
    // Every overlap term of a heard level is negative (fingerprint_distance.h), so the places with an
    // overlap are exactly those sharing an access point with the query.
    const size_t count = FinishPairs(pair, n, constant, score, s.visited.data(), s.visited_overlap.data());
    matches->places.assign(s.visited.data(), s.visited.data() + count);
    matches->distances.resize(count);
    model.fingerprints.FinishDistances(model.fingerprints.QuerySum(query), s.visited.data(),
                                       s.visited_overlap.data(), count, matches->distances.data());
  }
  for (const ApLevel& l : query.levels) s.query_level[l.ap] = 0;
}

void FastSparseLikelihoods(const SiteModel::Impl& model, const EncodedScan& query, SparseLikelihoods* out) {
  Scratch& s = scratch.Get();
  const PlaceDatabase& db = model.places;
  const uint32_t n = db.num_places();
  const uint32_t words = (n + 63) / 64, summary_words = (words + 63) / 64;
  // The bitmap is all zero between queries (each query clears what it set), whatever model the
  // thread served before.
  if (s.touched_bits.size() < words) s.touched_bits.resize(words, 0);
  if (s.touched_words.size() < summary_words) s.touched_words.resize(summary_words, 0);
  if (s.place_stamp.size() < n) s.place_stamp.resize(n, 0);
  if (s.first_touch.size() < n) s.first_touch.resize(n);
  s.pair.resize(2 * static_cast<size_t>(n));

  size_t heard = 0;
  const double constant = PrepareQuery(model, query, s, &heard);
  const uint32_t gen = s.generation;
  const double* base = model.tables.entry_base().data();
  double* pair = s.pair.data();
  uint32_t* stamp = s.place_stamp.data();

  // The touched places: the union of the touched access points' place words, then each of them,
  // in increasing order, started from its base as the dense pass starts every place (so that the
  // sums are FastLogLikelihoods' bit for bit), stamped, and listed. Only the summary words the
  // access points reached are read: none of this passes over the whole site.
  uint64_t* bits = s.touched_bits.data();
  uint64_t* summary = s.touched_words.data();
  const uint32_t* word_index = model.ap_places.word_index();
  const uint64_t* word_bits = model.ap_places.word_bits();
  uint32_t first_summary = summary_words, last_summary = 0;
  for (uint32_t ap : s.touched_aps) {
    const uint32_t begin = model.ap_places.begin(ap), end = model.ap_places.end(ap);
    if (begin == end) continue;
    first_summary = std::min(first_summary, word_index[begin] >> 6);
    last_summary = std::max(last_summary, word_index[end - 1] >> 6);
    // An access point's words increase, so most fall in the summary word of the one before: their
    // summary bits gather in a register (one read-modify-write in memory per word would wait for
    // the one before it).
    uint32_t summary_word = 0;
    uint64_t summary_bits = 0;
    for (uint32_t w = begin; w < end; ++w) {
      const uint32_t word = word_index[w];
      bits[word] |= word_bits[w];
      if (word >> 6 != summary_word) {
        summary[summary_word] |= summary_bits;
        summary_word = word >> 6;
        summary_bits = 0;
      }
      summary_bits |= uint64_t{1} << (word & 63);
    }
    summary[summary_word] |= summary_bits;
  }
  uint32_t* touched = s.first_touch.data();
  size_t count = 0;
  for (uint32_t sw = first_summary; sw <= last_summary && sw < summary_words; ++sw) {
    for (uint64_t word_set = summary[sw]; word_set != 0; word_set &= word_set - 1) {
      const uint32_t w = sw * 64 + static_cast<uint32_t>(__builtin_ctzll(word_set));
      for (uint64_t set = bits[w]; set != 0; set &= set - 1) {
        const uint32_t e = w * 64 + static_cast<uint32_t>(__builtin_ctzll(set));
#if defined(__SSE2__)
        _mm_storeu_pd(pair + 2 * static_cast<size_t>(e), _mm_load_sd(base + e));  // (base, 0) in one store
#else
        pair[2 * static_cast<size_t>(e)] = base[e];
        pair[2 * static_cast<size_t>(e) + 1] = 0.0;
#endif
        stamp[e] = gen;
        touched[count++] = e;
      }
      bits[w] = 0;
    }
    summary[sw] = 0;
  }

  // The places' postings only: the samples serve FAB-MAP's own new-place hypothesis, which the
  // sparse answer does not use.
  for (size_t a = 0; a < s.touched_aps.size(); ++a) AddPlacePostings(model, s.touched_aps[a], a < heard, s, pair);

  // As FinishPairs: the places with an overlap are those sharing an access point with the query.
  // The others (a few of the touched places) go to scratch first: sized for every touched place,
  // `out`'s own arrays would be value-initialized each query up to that size, then cut to the few.
  out->matched.places.resize(count);
  out->matched_ll.resize(count);
  if (s.visited_overlap.size() < count) s.visited_overlap.resize(count);
  if (s.other_place.size() < count) s.other_place.resize(count), s.other_ll.resize(count);
  uint32_t* matched_place = out->matched.places.data();
  double* matched_ll = out->matched_ll.data();
  double* overlap = s.visited_overlap.data();
  uint32_t* other_place = s.other_place.data();
  double* other_ll = s.other_ll.data();
  size_t matched = 0;
  for (size_t i = 0; i < count; ++i) {
    const uint32_t e = touched[i];
    const double* at = pair + 2 * static_cast<size_t>(e);
    const double ll = at[0] + constant;
    const double place_overlap = at[1];
    // Both slots written, one of them kept: no branch on the overlap. The others so far are the
    // places before i that were not matched. The overlap is nonzero (NaN included) exactly when its
    // bits other than the sign are.
    matched_place[matched] = e, matched_ll[matched] = ll, overlap[matched] = place_overlap;
    other_place[i - matched] = e, other_ll[i - matched] = ll;
    matched += (std::bit_cast<uint64_t>(place_overlap) << 1) != 0 ? 1 : 0;
  }
  const size_t others = count - matched;
  out->matched.places.resize(matched);
  out->matched_ll.resize(matched);
  out->others.assign(other_place, other_place + others);
  out->others_ll.assign(other_ll, other_ll + others);
  out->matched.distances.resize(matched);
  model.fingerprints.FinishDistances(model.fingerprints.QuerySum(query), out->matched.places.data(),
                                     s.visited_overlap.data(), matched, out->matched.distances.data());
  out->base = base;
  out->sums = pair;
  out->areas = &model.areas;
  out->by_base = model.tables.places_by_base().data();
  out->constant = constant;
  out->num_places = n;
  out->stamp = stamp;
  out->generation = gen;
  for (const ApLevel& l : query.levels) s.query_level[l.ap] = 0;
}

}  // namespace fabloc
