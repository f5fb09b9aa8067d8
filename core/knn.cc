// Weighted kNN fingerprinting with powed RSSI and Sorensen distance; see knn.h.
//
// With a query q and a training scan b (sums Q and B), Sorensen's distance is
//   d = sum_i |q_i - b_i| / (Q + B) = 1 - 2 M / (Q + B),  M = sum_{i heard by both} min(q_i, b_i),
// so only scans sharing an access point with the query can be nearer than 1. The search is exact
// and prunes: the query's access points are visited strongest first, each through its postings
// (the scans that heard it, strongest reading first). A scan met there is scored exactly from its
// own readings, unless an upper bound U on its M already puts it behind the k-th nearest so far:
// M <= B gives 1 - d = 2 M / (Q + B) <= 2 min(U, B) / (Q + B) <= 2 U / (Q + U), and U is its
// reading's min(q_i, b_i), plus the query's weight on the access points still to visit, plus the
// readings left unvisited in the lists cut short before. Postings are strongest first, so once a
// reading cannot qualify, neither can the rest of its list; once the weight left cannot, the
// search stops. Ties in distance go to the lower scan index, as with a full sort.
//
// A query at several RSSI shifts (LocalizeAtBestShift) is searched in two passes. The first shift
// is searched alone, to its end: its mean distance mu is exact. The others share one visit of the
// postings: per scan met it sums M at every shift, the bounds are kept per shift, each list is
// visited as far as the shift that needs most of it, the visit stops once no shift can still meet
// a new scan, and a scan is scored at every shift at once (one walk of its readings). The bound U
// above holds for any order and any cuts, so each shift's k nearest are exactly those of its own
// search. But each of these shifts is searched only for the scans nearer than its ceiling c (a
// little above mu): the cutoff is the lesser of its k-th nearest so far and c. When the k-th
// nearest ends at or below c, nothing nearer was left out: the shift's k nearest are exact. Else
// every scan not among its k nearest so far is farther than c, so its final k nearest are, one
// by one, at least those clipped at c; when their mean exceeds the best mean so far the shift
// loses, else (rarely) it is searched again to its end. A shift that loses (most do, by far) is so
// found at a share of its own search's cost, and none that ties or wins is dropped.
#include "core/knn.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <span>
#include <string_view>
#include <utility>

namespace fabloc {
namespace {

// A bound only prunes a scan that it puts this far behind: the exact distances and the bounds are
// both summed in doubles, whose rounding (about 1e-16 of the sums) must never prune a scan that
// ties or wins.
constexpr double kPruneMargin = 1e-9;
// The shifts after the first are searched only for the scans nearer than their ceiling, the
// first shift's mean distance and this share more; the postings are visited as far as for scans
// kVisitStretch times as far (which meets more scans, but bounds those met closer, so that fewer
// are scored). Speed settings, chosen on localize_bench: the answers do not depend on them.
constexpr double kCeilingSlack = 0.05;
constexpr double kVisitStretch = 2.0;

struct Neighbour {
  double distance;
  uint32_t scan;
  bool operator<(const Neighbour& o) const {
    return distance < o.distance || (distance == o.distance && scan < o.scan);
  }
};

// A reading of the query on a known access point.
struct KnownReading {
  uint32_t ap;
  double rssi_dbm;
};

// A neighbour's weight in the votes and the position.
double NeighbourWeight(double distance) { return 1.0 / (distance + 1e-6); }

// The mean distance of the k nearest (`nearest`, nearest first), summed nearest first.
double MeanDistance(const std::vector<Neighbour>& nearest) {
  double sum = 0.0;
  for (const Neighbour& n : nearest) sum += n.distance;
  return nearest.empty() ? 1.0 : sum / static_cast<double>(nearest.size());
}

// Checks a scan's readings for non-finite RSSI and duplicate BSSIDs; `what` names the scan.
Status ValidateReadings(const std::vector<Reading>& readings, const std::string& what) {
  for (const Reading& r : readings) {
    if (!std::isfinite(r.rssi_dbm)) {
      return Status::InvalidArgument(what + ": the reading for BSSID \"" + r.bssid + "\" has a non-finite RSSI");
    }
  }
  std::vector<std::string_view> names;
  names.reserve(readings.size());
  for (const Reading& r : readings) names.emplace_back(r.bssid);
  std::sort(names.begin(), names.end());
  auto dup = std::adjacent_find(names.begin(), names.end());
  if (dup != names.end()) {
    return Status::InvalidArgument(what + ": BSSID \"" + std::string(*dup) + "\" appears more than once");
  }
  return Status::Ok();
}

// Picks the label with the largest total weight; ties go to the label met first (the nearest).
template <typename LabelOf>
int32_t WeightedVote(const std::vector<Neighbour>& neighbours, const std::vector<double>& weights, LabelOf label_of) {
  thread_local std::vector<std::pair<int32_t, double>> totals;
  totals.clear();
  for (size_t i = 0; i < neighbours.size(); ++i) {
    const auto labelled = label_of(neighbours[i].scan);
    if (!labelled.first) continue;
    const int32_t label = labelled.second;  // not a structured binding: clang 14 cannot capture those
    auto it = std::find_if(totals.begin(), totals.end(), [&](const auto& t) { return t.first == label; });
    if (it == totals.end()) {
      totals.emplace_back(label, weights[i]);
    } else {
      it->second += weights[i];
    }
  }
  size_t best = 0;
  for (size_t i = 1; i < totals.size(); ++i) {
    if (totals[i].second > totals[best].second) best = i;
  }
  return totals[best].first;
}

}  // namespace

double PowedRssi(double rssi_dbm, double min_rssi_dbm, double beta) {
  const double r = std::clamp(rssi_dbm, min_rssi_dbm, 0.0);
  return std::pow((r - min_rssi_dbm + 1.0) / (-min_rssi_dbm + 1.0), beta);
}

struct KnnLocalizer::Impl {
  KnnOptions options;
  Vocabulary vocabulary;
  // Per access point a, the scans that heard it: posting_scans/values[ap_offsets[a] .. ap_offsets[a + 1]),
  // the strongest reading first (ties: lower scan first).
  std::vector<uint32_t> ap_offsets;
  std::vector<uint32_t> posting_scans;
  std::vector<float> posting_values;
  // Per scan s, its readings as heard, scan_readings[scan_spans[s].begin .. end), and the sum of
  // their powed values: each side by side in memory, as a scan scored reads them together.
  struct ScanSpan {
    uint32_t begin = 0;
    uint32_t end = 0;
    double sum = 0.0;
  };
  struct ScanReading {
    uint32_t ap;
    float value;
  };
  std::vector<ScanSpan> scan_spans;
  std::vector<ScanReading> scan_readings;
  std::vector<Location> locations;

  double Powed(double rssi_dbm) const { return PowedRssi(rssi_dbm, options.min_rssi_dbm, options.beta); }
  // The query's known access points (in reading order) and its count of unknown BSSIDs; names what
  // is wrong.
  Status Known(const std::vector<Reading>& readings, std::vector<KnownReading>* known, int32_t* unknown) const;
  // The best of `shifts` (dB added to every RSSI) for the query `known`: the first whose k nearest
  // scans have the least mean distance. Its k nearest are nearest[best], nearest first; the lists
  // of shifts shown to lose are left incomplete.
  size_t Nearest(const std::vector<KnownReading>& known, std::span<const double> shifts,
                 std::vector<Neighbour>* nearest) const;
  // Nearest for kShifts shifts (compiled per count, so that the loops over the shifts unroll), each
  // searched only for scans nearer than its ceiling (2: every scan). settled[j] tells whether
  // nearest[j] are its k nearest; if not, every other scan is farther than the ceiling.
  template <size_t kShifts>
  void NearestAt(const std::vector<KnownReading>& known, const double* shift_dbs, const double* ceilings,
                 std::vector<Neighbour>* nearest, bool* settled) const;
  // The exact distances of scan s to the query at each of kShifts shifts: query_value[a * kShifts + j]
  // is its powed value on access point a at shift j (0: not heard), query_sums[j] its sum.
  template <size_t kShifts>
  void Distances(uint32_t s, const double* query_value, const double* query_sums, double* out) const;
  // The answer whose k nearest are `nearest` (nearest first).
  KnnAnswer Answer(const std::vector<Neighbour>& nearest, int32_t unknown) const;
};

KnnLocalizer::KnnLocalizer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
KnnLocalizer::~KnnLocalizer() = default;

StatusOr<std::unique_ptr<KnnLocalizer>> KnnLocalizer::Build(const std::vector<LabelledScan>& scans,
                                                            const KnnOptions& options) {
  if (options.k < 1) return Status::InvalidArgument("kNN: k must be at least 1, got " + std::to_string(options.k));
  if (!std::isfinite(options.min_rssi_dbm) || options.min_rssi_dbm >= 0.0) {
    return Status::InvalidArgument("kNN: min_rssi_dbm must be a finite negative number, got " +
                                   std::to_string(options.min_rssi_dbm));
  }
  if (!std::isfinite(options.beta) || options.beta <= 0.0) {
    return Status::InvalidArgument("kNN: beta must be a finite positive number, got " + std::to_string(options.beta));
  }
  if (scans.empty()) return Status::InvalidArgument("kNN: no training scans");
  if (scans.size() > UINT32_MAX) return Status::InvalidArgument("kNN: too many training scans");
  size_t readings = 0;
  for (size_t i = 0; i < scans.size(); ++i) {
    FABLOC_RETURN_IF_ERROR(ValidateReadings(scans[i].readings, "kNN training scan " + std::to_string(i)));
    readings += scans[i].readings.size();
  }
  if (readings > UINT32_MAX) return Status::InvalidArgument("kNN: too many training readings");

  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->vocabulary = VocabularyFromScans(scans);
  impl->scan_spans.resize(scans.size());
  impl->scan_readings.reserve(readings);
  impl->locations.reserve(scans.size());
  std::vector<uint32_t> heard(impl->vocabulary.size() + 1, 0);
  for (size_t s = 0; s < scans.size(); ++s) {
    Impl::ScanSpan& span = impl->scan_spans[s];
    span.begin = static_cast<uint32_t>(impl->scan_readings.size());
    for (const Reading& r : scans[s].readings) {
      const auto ap = static_cast<uint32_t>(impl->vocabulary.Find(r.bssid));
      const auto value = static_cast<float>(impl->Powed(r.rssi_dbm));
      impl->scan_readings.push_back(Impl::ScanReading{ap, value});
      span.sum += value;
      ++heard[ap + 1];
    }
    span.end = static_cast<uint32_t>(impl->scan_readings.size());
    impl->locations.push_back(scans[s].location);
  }
  for (size_t a = 0; a + 1 < heard.size(); ++a) heard[a + 1] += heard[a];
  impl->ap_offsets = heard;
  impl->posting_scans.resize(readings);
  impl->posting_values.resize(readings);
  for (uint32_t s = 0; s < scans.size(); ++s) {
    for (uint32_t i = impl->scan_spans[s].begin; i < impl->scan_spans[s].end; ++i) {
      const uint32_t slot = heard[impl->scan_readings[i].ap]++;
      impl->posting_scans[slot] = s;
      impl->posting_values[slot] = impl->scan_readings[i].value;
    }
  }
  std::vector<std::pair<float, uint32_t>> list;
  for (size_t a = 0; a + 1 < impl->ap_offsets.size(); ++a) {
    const uint32_t first = impl->ap_offsets[a], last = impl->ap_offsets[a + 1];
    list.clear();
    for (uint32_t i = first; i < last; ++i) list.emplace_back(impl->posting_values[i], impl->posting_scans[i]);
    std::sort(list.begin(), list.end(), [](const auto& x, const auto& y) {
      return x.first > y.first || (x.first == y.first && x.second < y.second);
    });
    for (uint32_t i = first; i < last; ++i) {
      impl->posting_values[i] = list[i - first].first;
      impl->posting_scans[i] = list[i - first].second;
    }
  }
  return std::unique_ptr<KnnLocalizer>(new KnnLocalizer(std::move(impl)));
}

Status KnnLocalizer::Impl::Known(const std::vector<Reading>& readings, std::vector<KnownReading>* known,
                                 int32_t* unknown) const {
  FABLOC_RETURN_IF_ERROR(ValidateReadings(readings, "scan"));
  known->clear();
  *unknown = 0;
  for (const Reading& r : readings) {
    const int32_t ap = vocabulary.Find(r.bssid);
    if (ap < 0) {
      ++*unknown;
      continue;
    }
    known->push_back(KnownReading{static_cast<uint32_t>(ap), r.rssi_dbm});
  }
  if (known->empty()) {
    return Status::InvalidArgument("scan: none of its " + std::to_string(readings.size()) +
                                   " BSSIDs is known to the site");
  }
  return Status::Ok();
}

template <size_t kShifts>
void KnnLocalizer::Impl::Distances(uint32_t s, const double* query_value, const double* query_sums, double* out) const {
  constexpr size_t shifts = kShifts;
  double overlap[kShifts] = {};  // per shift, the sum over shared access points of |q - b| - q - b
  const ScanSpan span = scan_spans[s];
  for (uint32_t i = span.begin; i < span.end; ++i) {
    // Where the query does not hear the access point (q = 0), the term is exactly +0: no branch.
    const double* q = query_value + static_cast<size_t>(scan_readings[i].ap) * shifts;
    const double b = scan_readings[i].value;
    for (size_t j = 0; j < shifts; ++j) overlap[j] += std::abs(q[j] - b) - q[j] - b;
  }
  for (size_t j = 0; j < shifts; ++j) {
    const double total = query_sums[j] + span.sum;
    out[j] = (total + overlap[j]) / total;
  }
}

template <size_t kShifts>
void KnnLocalizer::Impl::NearestAt(const std::vector<KnownReading>& known, const double* shift_dbs,
                                   const double* ceilings, std::vector<Neighbour>* nearest, bool* settled) const {
  // Per-thread scratch, left as found after every query except `stamp`: the query's value per
  // access point and shift; per scan and shift the M summed so far over the visited postings (0:
  // not met) and per scan a stamp marking the scans scored exactly (at every shift at once); the
  // scans met; the visiting order.
  thread_local std::vector<double> query_value;
  thread_local std::vector<float> partial;
  thread_local std::vector<uint32_t> stamp;
  thread_local uint32_t generation = 0;
  thread_local std::vector<uint32_t> met;
  thread_local std::vector<uint32_t> order;
  thread_local std::vector<double> ordered_value;
  thread_local std::vector<float> ordered_value_above;
  thread_local std::vector<double> weight_left;
  thread_local std::vector<std::pair<double, uint32_t>> leaders[kShifts];
  const size_t n = locations.size();
  constexpr size_t shifts = kShifts;
  if (query_value.size() < vocabulary.size() * shifts) query_value.resize(vocabulary.size() * shifts, 0.0);
  if (partial.size() < n * shifts) partial.resize(n * shifts, 0.0f);
  if (stamp.size() < n) stamp.resize(n, 0);
  if (++generation == 0) {
    std::fill(stamp.begin(), stamp.end(), 0);
    generation = 1;
  }
  // The query's values and sums per shift, the sums in reading order as Localize of a shifted copy
  // adds them.
  double query_sum[kShifts] = {};
  for (const KnownReading& r : known) {
    double* value = query_value.data() + static_cast<size_t>(r.ap) * shifts;
    for (size_t j = 0; j < shifts; ++j) {
      value[j] = Powed(r.rssi_dbm + shift_dbs[j]);
      query_sum[j] += value[j];
    }
  }
  // Access points strongest first at the first shift (the order serves the bounds at every shift:
  // any order keeps them valid).
  order.resize(known.size());
  for (size_t i = 0; i < known.size(); ++i) order[i] = known[i].ap;
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
    const double va = query_value[a * shifts], vb = query_value[b * shifts];
    return va > vb || (va == vb && a < b);
  });
  const size_t terms = order.size();
  ordered_value.resize(terms * shifts);
  ordered_value_above.resize(terms * shifts);
  for (size_t v = 0; v < terms; ++v) {
    std::copy_n(query_value.data() + static_cast<size_t>(order[v]) * shifts, shifts, ordered_value.data() + v * shifts);
    for (size_t j = 0; j < shifts; ++j) {
      const double value = ordered_value[v * shifts + j];
      float above = static_cast<float>(value);
      if (static_cast<double>(above) < value) above = std::nextafter(above, std::numeric_limits<float>::infinity());
      ordered_value_above[v * shifts + j] = above;
    }
  }
  // The partial M are summed in floats (half the scratch of doubles) from terms min(q, b) at
  // least the exact ones: each of the n <= terms additions rounds by at most half an epsilon, so
  // the exact sum is at most the float sum times `float_slack`.
  const double float_slack = 1.0 + static_cast<double>(terms + 1) * std::numeric_limits<float>::epsilon();
  // weight_left[v * shifts + j]: the query's weight at shift j on order[v ..].
  weight_left.assign((terms + 1) * shifts, 0.0);
  for (size_t v = terms; v-- > 0;) {
    for (size_t j = 0; j < shifts; ++j) {
      weight_left[v * shifts + j] = weight_left[(v + 1) * shifts + j] + ordered_value[v * shifts + j];
    }
  }
  size_t met_count = 0;  // the scans met are met[0 .. met_count)

  const size_t k = std::min(static_cast<size_t>(options.k), n);
  for (size_t j = 0; j < shifts; ++j) nearest[j].clear();  // max-heaps: the farthest of the nearest so far on top
  // Per shift: a scan of sum B whose M is at most U is left out when 2 min(U, B) / (Q + B) falls
  // short of `reach`, 1 - the cutoff less the margin, that is, for unknown B, when U <
  // `unmet_reach`. The cutoff is the lesser of the k-th nearest distance so far and the ceiling (2,
  // no cutoff: reach -1, nothing is left out, while fewer than k and no ceiling). The postings are
  // visited for `visit_reach`, at a cutoff kVisitStretch times the ceiling (never nearer than the
  // cutoff, so every scan that passes it is met).
  double reach[kShifts], unmet_reach[kShifts], visit_reach[kShifts];
  // The least bound U on a scan's M that may still put it nearer than `cutoff` (-1 with no cutoff).
  auto unmet_reach_at = [&](double cutoff, size_t j) {
    if (cutoff >= 2.0) return -1.0;
    const double r = 1.0 - cutoff - kPruneMargin;
    return r * query_sum[j] / (2.0 - r);
  };
  auto update_reach = [&](size_t j) {
    const double kth = nearest[j].size() == k ? nearest[j].front().distance : 2.0;
    const double cutoff = std::min(kth, ceilings[j]);
    reach[j] = cutoff >= 2.0 ? -1.0 : 1.0 - cutoff - kPruneMargin;
    unmet_reach[j] = unmet_reach_at(cutoff, j);
    visit_reach[j] = unmet_reach_at(std::min(kth, ceilings[j] * kVisitStretch), j);
  };
  auto hopeless = [&](size_t j, double bound, double scan_sum) {
    return 2.0 * std::min(bound, scan_sum) < reach[j] * (query_sum[j] + scan_sum);
  };
  auto score = [&](uint32_t s) {
    if (stamp[s] == generation) return;
    stamp[s] = generation;
    double distance[kShifts];
    Distances<kShifts>(s, query_value.data(), query_sum, distance);
    for (size_t j = 0; j < shifts; ++j) {
      std::vector<Neighbour>& heap = nearest[j];
      const Neighbour candidate{distance[j], s};
      if (heap.size() < k) {
        heap.push_back(candidate);
        std::push_heap(heap.begin(), heap.end());
      } else if (candidate < heap.front()) {
        std::pop_heap(heap.begin(), heap.end());
        heap.back() = candidate;
        std::push_heap(heap.begin(), heap.end());
      }
      update_reach(j);
    }
  };
  for (size_t j = 0; j < shifts; ++j) update_reach(j);
  // Scores, per shift without a ceiling (one with a ceiling prunes from the start), the k scans met
  // with the largest M so far: the likely nearest, whose distances let the bounds prune the rest.
  auto score_leaders = [&]() {
    auto greater = [](const auto& x, const auto& y) { return x > y; };
    for (size_t j = 0; j < shifts; ++j) leaders[j].clear();
    for (size_t i = 0; i < met_count; ++i) {
      const uint32_t s = met[i];
      const float* m = partial.data() + static_cast<size_t>(s) * shifts;
      for (size_t j = 0; j < shifts; ++j) {
        if (ceilings[j] < 2.0) continue;
        std::vector<std::pair<double, uint32_t>>& top = leaders[j];
        if (top.size() < k) {
          top.emplace_back(m[j], s);
          std::push_heap(top.begin(), top.end(), greater);
        } else if (m[j] > top.front().first) {
          std::pop_heap(top.begin(), top.end(), greater);
          top.back() = {m[j], s};
          std::push_heap(top.begin(), top.end(), greater);
        }
      }
    }
    for (size_t j = 0; j < shifts; ++j) {
      if (ceilings[j] < 2.0) continue;
      for (const auto& leader : leaders[j]) score(leader.second);
    }
  };

  // First, per shift without a ceiling, a few scans likely near: those that heard the strongest
  // access point as loud as the query did, or nearest to it. Their distances let the bounds prune
  // from the first postings on.
  if (terms > 0) {
    const uint32_t ap = order[0];
    const float* first = posting_values.data() + ap_offsets[ap];
    const float* last = posting_values.data() + ap_offsets[ap + 1];
    for (size_t j = 0; j < shifts; ++j) {
      if (ceilings[j] < 2.0) continue;
      const double q = ordered_value[j];
      const float* mid = std::partition_point(first, last, [&](float b) { return b > q; });
      const float* from = mid - std::min<ptrdiff_t>(static_cast<ptrdiff_t>(k + 1) / 2, mid - first);
      const float* to = std::min(last, from + static_cast<ptrdiff_t>(k));
      for (const float* b = from; b != to; ++b) score(posting_scans[static_cast<size_t>(b - posting_values.data())]);
    }
  }
  // Per shift, the most that the postings cut short can add to a scan's M.
  double unvisited[kShifts] = {};
  size_t visited = 0;  // the access points order[0 .. visited) have been visited
  for (; visited < terms; ++visited) {
    const double* q = ordered_value.data() + visited * shifts;
    const uint32_t ap = order[visited];
    const float* first = posting_values.data() + ap_offsets[ap];
    const float* last = posting_values.data() + ap_offsets[ap + 1];
    // Per shift still searching (a scan not met yet could still enter its k nearest: it shares at
    // most the access points from here on and the cut-short postings), the postings whose
    // min(q, b) plus what comes after reaches unmet_reach: a prefix, the values descending. The
    // visit takes the longest of those prefixes.
    const float* cut = first;
    bool searching = false;
    for (size_t j = 0; j < shifts; ++j) {
      if (unvisited[j] + weight_left[visited * shifts + j] < visit_reach[j]) continue;
      searching = true;
      const double need = visit_reach[j] - (unvisited[j] + weight_left[(visited + 1) * shifts + j]);
      if (need > q[j]) continue;
      cut = std::partition_point(cut, last, [&](float b) { return !(b < need); });
    }
    if (!searching) break;
    if (met.size() < met_count + static_cast<size_t>(cut - first)) met.resize(met_count + static_cast<size_t>(cut - first));
    if (cut != last) {
      for (size_t j = 0; j < shifts; ++j) unvisited[j] += std::min(q[j], static_cast<double>(*cut));
    }
    const float* q_above = ordered_value_above.data() + visited * shifts;
    for (const float* b = first; b != cut; ++b) {
      const uint32_t s = posting_scans[static_cast<size_t>(b - posting_values.data())];
      float* m = partial.data() + static_cast<size_t>(s) * shifts;
      met[met_count] = s;  // kept only if s is met here first (no branch to mispredict)
      met_count += m[0] == 0.0f;
      for (size_t j = 0; j < shifts; ++j) m[j] += std::min(q_above[j], *b);
    }
    if (visited == 0) score_leaders();
  }
  // Every scan that can still enter a shift's k nearest has been met; score those whose bound
  // allows at some shift.
  double rest[kShifts];
  for (size_t j = 0; j < shifts; ++j) rest[j] = unvisited[j] + weight_left[visited * shifts + j];
  for (size_t i = 0; i < met_count; ++i) {
    const uint32_t s = met[i];
    float* m = partial.data() + static_cast<size_t>(s) * shifts;
    double bound[kShifts];
    for (size_t j = 0; j < shifts; ++j) bound[j] = static_cast<double>(m[j]) * float_slack + rest[j];
    // U < unmet_reach is hopeless whatever B (the test above without min(U, B)): most scans fail
    // it at every shift without reading their sum.
    bool may_enter = false;
    for (size_t j = 0; j < shifts; ++j) may_enter |= !(bound[j] < unmet_reach[j]);
    if (may_enter) {
      for (size_t j = 0; j < shifts; ++j) {
        if (!hopeless(j, bound[j], scan_spans[s].sum)) {
          score(s);
          break;
        }
      }
    }
    std::fill_n(m, shifts, 0.0f);
  }
  for (const KnownReading& r : known) std::fill_n(query_value.data() + static_cast<size_t>(r.ap) * shifts, shifts, 0.0);
  for (size_t j = 0; j < shifts; ++j) {
    std::vector<Neighbour>& heap = nearest[j];
    // Pruned at the cutoff min(k-th nearest, ceiling), which only fell: a scan left out is
    // farther than the final cutoff, so the list is settled when that is its k-th nearest.
    settled[j] = ceilings[j] >= (heap.size() == k ? heap.front().distance : 2.0);
    if (!settled[j]) continue;
    // Fewer than k scans share an access point (nothing was pruned then): the first scans that
    // share none complete the k, at distance 1.
    for (uint32_t s = 0; s < n && heap.size() < k; ++s) {
      if (stamp[s] != generation) {
        heap.push_back(Neighbour{1.0, s});
        std::push_heap(heap.begin(), heap.end());
      }
    }
    std::sort_heap(heap.begin(), heap.end());
  }
}

size_t KnnLocalizer::Impl::Nearest(const std::vector<KnownReading>& known, std::span<const double> shifts,
                                   std::vector<Neighbour>* nearest) const {
  // NearestAt for 1 to kMaxShifts - 1 shifts: the shifts after the first.
  static constexpr auto kByCount = []<size_t... kCounts>(std::index_sequence<kCounts...>) {
    return std::array{&Impl::NearestAt<kCounts + 1>...};
  }(std::make_index_sequence<kMaxShifts - 1>());
  const size_t k = std::min(static_cast<size_t>(options.k), locations.size());
  constexpr double kEvery[kMaxShifts] = {2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0};
  bool settled[kMaxShifts];
  NearestAt<1>(known, shifts.data(), kEvery, nearest, settled);
  size_t best = 0;
  double best_mean = MeanDistance(nearest[0]);
  if (shifts.size() == 1) return best;
  // The other shifts, in one search, each only for the scans nearer than its ceiling (knn.cc's top
  // comment).
  const double ceiling = std::min(1.0, best_mean * (1.0 + kCeilingSlack) + kPruneMargin);
  double ceilings[kMaxShifts];
  std::fill_n(ceilings, shifts.size() - 1, ceiling);
  (this->*kByCount[shifts.size() - 2])(known, shifts.data() + 1, ceilings, nearest + 1, settled + 1);
  for (size_t j = 1; j < shifts.size(); ++j) {
    if (!settled[j]) {
      // Every scan not among its k nearest so far is farther than the ceiling (at most 1, the
      // distance of a scan sharing no access point): its final k nearest are, one by one, at
      // least those clipped at the ceiling. When their mean exceeds the best mean, it is farther
      // than an earlier shift: it loses (the margin keeps the rounding of both sums, and of the
      // final mean summed nearest first, from dropping a shift that ties or wins). Else it is
      // searched again, to its end.
      double clipped = static_cast<double>(k - nearest[j].size()) * ceiling;
      for (const Neighbour& h : nearest[j]) clipped += std::min(h.distance, ceiling);
      if (clipped / static_cast<double>(k) > best_mean + kPruneMargin) continue;
      NearestAt<1>(known, shifts.data() + j, kEvery, nearest + j, settled + j);
    }
    const double mean = MeanDistance(nearest[j]);
    if (mean < best_mean) {
      best = j;
      best_mean = mean;
    }
  }
  return best;
}

KnnAnswer KnnLocalizer::Impl::Answer(const std::vector<Neighbour>& nearest, int32_t unknown) const {
  thread_local std::vector<double> weights;
  weights.resize(nearest.size());
  for (size_t i = 0; i < nearest.size(); ++i) weights[i] = NeighbourWeight(nearest[i].distance);
  KnnAnswer answer;
  answer.unknown_bssids = unknown;
  answer.mean_distance = MeanDistance(nearest);
  int32_t building = WeightedVote(nearest, weights, [&](uint32_t s) {
    return std::make_pair(true, locations[s].building);
  });
  int32_t floor = WeightedVote(nearest, weights, [&](uint32_t s) {
    return std::make_pair(locations[s].building == building, locations[s].floor);
  });
  double wx = 0.0, wy = 0.0, wsum = 0.0, building_weight = 0.0;
  for (size_t i = 0; i < nearest.size(); ++i) {
    const Location& loc = locations[nearest[i].scan];
    if (loc.building != building) continue;
    building_weight += weights[i];
    auto vote = std::find_if(answer.floor_votes.begin(), answer.floor_votes.end(),
                             [&](const auto& v) { return v.first == loc.floor; });
    if (vote == answer.floor_votes.end()) {
      answer.floor_votes.emplace_back(loc.floor, weights[i]);
    } else {
      vote->second += weights[i];
    }
    if (loc.floor != floor) continue;
    wx += weights[i] * loc.x;
    wy += weights[i] * loc.y;
    wsum += weights[i];
  }
  for (auto& vote : answer.floor_votes) vote.second /= building_weight;
  answer.location = Location{building, floor, wx / wsum, wy / wsum};
  return answer;
}

StatusOr<std::vector<KnnNeighbour>> KnnLocalizer::Neighbours(const std::vector<Reading>& readings) const {
  thread_local std::vector<KnownReading> known;
  std::vector<Neighbour> nearest;
  int32_t unknown = 0;
  FABLOC_RETURN_IF_ERROR(impl_->Known(readings, &known, &unknown));
  constexpr double kUnshifted[] = {0.0};
  impl_->Nearest(known, kUnshifted, &nearest);
  std::vector<KnnNeighbour> out(nearest.size());
  for (size_t i = 0; i < nearest.size(); ++i) {
    out[i] = KnnNeighbour{nearest[i].scan, nearest[i].distance, NeighbourWeight(nearest[i].distance)};
  }
  return out;
}

StatusOr<KnnAnswer> KnnLocalizer::Localize(const std::vector<Reading>& readings) const {
  constexpr double kUnshifted[] = {0.0};
  return LocalizeAtBestShift(readings, kUnshifted);
}

StatusOr<KnnAnswer> KnnLocalizer::LocalizeAtBestShift(const std::vector<Reading>& readings,
                                                      std::span<const double> shifts_db) const {
  if (shifts_db.empty() || shifts_db.size() > kMaxShifts) {
    return Status::InvalidArgument("kNN: between 1 and " + std::to_string(kMaxShifts) + " RSSI shifts, got " +
                                   std::to_string(shifts_db.size()));
  }
  thread_local std::vector<KnownReading> known;
  int32_t unknown = 0;
  FABLOC_RETURN_IF_ERROR(impl_->Known(readings, &known, &unknown));
  // The shifts under which every reading stays finite (a shifted copy with a non-finite reading
  // is refused by Localize).
  double tried[kMaxShifts];
  size_t tries = 0;
  for (double shift : shifts_db) {
    const bool finite = std::all_of(readings.begin(), readings.end(),
                                    [&](const Reading& r) { return std::isfinite(r.rssi_dbm + shift); });
    if (finite) tried[tries++] = shift;
  }
  if (tries == 0) return Status::InvalidArgument("scan: every RSSI shift tried makes a reading non-finite");
  thread_local std::vector<Neighbour> nearest[kMaxShifts];
  const size_t best = impl_->Nearest(known, std::span<const double>(tried, tries), nearest);
  return impl_->Answer(nearest[best], unknown);
}

}  // namespace fabloc
