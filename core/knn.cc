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
#include "core/knn.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string_view>
#include <utility>

namespace fabloc {
namespace {

// A bound only prunes a scan that it puts this far behind: the exact distances and the bounds are
// both summed in doubles, whose rounding (about 1e-16 of the sums) must never prune a scan that
// ties or wins.
constexpr double kPruneMargin = 1e-9;

struct Neighbour {
  double distance;
  uint32_t scan;
  bool operator<(const Neighbour& o) const {
    return distance < o.distance || (distance == o.distance && scan < o.scan);
  }
};

// A known access point of the query and its powed value.
struct Term {
  uint32_t ap;
  double value;
};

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
  // Per scan s, its readings as heard: scan_aps/values[scan_offsets[s] .. scan_offsets[s + 1]).
  std::vector<uint32_t> scan_offsets;
  std::vector<uint32_t> scan_aps;
  std::vector<float> scan_values;
  std::vector<double> scan_sums;  // sum of powed values per scan
  std::vector<Location> locations;

  double Powed(double rssi_dbm) const { return PowedRssi(rssi_dbm, options.min_rssi_dbm, options.beta); }
  // The query's known terms (in reading order) and its count of unknown BSSIDs; names what is wrong.
  Status Terms(const std::vector<Reading>& readings, std::vector<Term>* terms, int32_t* unknown) const;
  // The k nearest scans to the query `terms` (sum `query_sum`), nearest first, into `out`.
  void Nearest(const std::vector<Term>& terms, double query_sum, std::vector<Neighbour>* out) const;
  // The exact distance of scan s to the query whose powed values per access point are `query_value`.
  double Distance(uint32_t s, const std::vector<double>& query_value, double query_sum) const;
  // The nearest of `readings` with their weights.
  Status Search(const std::vector<Reading>& readings, std::vector<Neighbour>* nearest, std::vector<double>* weights,
                int32_t* unknown) const;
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
  impl->scan_offsets.reserve(scans.size() + 1);
  impl->scan_offsets.push_back(0);
  impl->scan_aps.reserve(readings);
  impl->scan_values.reserve(readings);
  impl->scan_sums.assign(scans.size(), 0.0);
  impl->locations.reserve(scans.size());
  std::vector<uint32_t> heard(impl->vocabulary.size() + 1, 0);
  for (size_t s = 0; s < scans.size(); ++s) {
    for (const Reading& r : scans[s].readings) {
      const auto ap = static_cast<uint32_t>(impl->vocabulary.Find(r.bssid));
      const auto value = static_cast<float>(impl->Powed(r.rssi_dbm));
      impl->scan_aps.push_back(ap);
      impl->scan_values.push_back(value);
      impl->scan_sums[s] += value;
      ++heard[ap + 1];
    }
    impl->scan_offsets.push_back(static_cast<uint32_t>(impl->scan_aps.size()));
    impl->locations.push_back(scans[s].location);
  }
  for (size_t a = 0; a + 1 < heard.size(); ++a) heard[a + 1] += heard[a];
  impl->ap_offsets = heard;
  impl->posting_scans.resize(readings);
  impl->posting_values.resize(readings);
  for (uint32_t s = 0; s < scans.size(); ++s) {
    for (uint32_t i = impl->scan_offsets[s]; i < impl->scan_offsets[s + 1]; ++i) {
      const uint32_t slot = heard[impl->scan_aps[i]]++;
      impl->posting_scans[slot] = s;
      impl->posting_values[slot] = impl->scan_values[i];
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

Status KnnLocalizer::Impl::Terms(const std::vector<Reading>& readings, std::vector<Term>* terms,
                                 int32_t* unknown) const {
  FABLOC_RETURN_IF_ERROR(ValidateReadings(readings, "scan"));
  terms->clear();
  *unknown = 0;
  for (const Reading& r : readings) {
    const int32_t ap = vocabulary.Find(r.bssid);
    if (ap < 0) {
      ++*unknown;
      continue;
    }
    terms->push_back(Term{static_cast<uint32_t>(ap), Powed(r.rssi_dbm)});
  }
  if (terms->empty()) {
    return Status::InvalidArgument("scan: none of its " + std::to_string(readings.size()) +
                                   " BSSIDs is known to the site");
  }
  return Status::Ok();
}

double KnnLocalizer::Impl::Distance(uint32_t s, const std::vector<double>& query_value, double query_sum) const {
  double overlap = 0.0;  // sum over shared access points of |q - b| - q - b
  for (uint32_t i = scan_offsets[s]; i < scan_offsets[s + 1]; ++i) {
    const double q = query_value[scan_aps[i]];
    if (q > 0.0) {
      const double b = scan_values[i];
      overlap += std::abs(q - b) - q - b;
    }
  }
  const double total = query_sum + scan_sums[s];
  return (total + overlap) / total;
}

void KnnLocalizer::Impl::Nearest(const std::vector<Term>& terms, double query_sum, std::vector<Neighbour>* out) const {
  // Per-thread scratch, left as found after every query except `stamp`: the query's value per
  // access point; per scan the M summed so far over the visited postings (0: not met) and a stamp
  // marking the scans scored exactly; the scans met; the visiting order.
  thread_local std::vector<double> query_value;
  thread_local std::vector<double> partial;
  thread_local std::vector<uint32_t> stamp;
  thread_local uint32_t generation = 0;
  thread_local std::vector<uint32_t> met;
  thread_local std::vector<Term> order;
  thread_local std::vector<double> weight_left;
  thread_local std::vector<std::pair<double, uint32_t>> leaders;
  const size_t n = locations.size();
  if (query_value.size() < vocabulary.size()) query_value.resize(vocabulary.size(), 0.0);
  if (partial.size() < n) partial.resize(n, 0.0);
  if (stamp.size() < n) stamp.resize(n, 0);
  if (++generation == 0) {
    std::fill(stamp.begin(), stamp.end(), 0);
    generation = 1;
  }
  for (const Term& t : terms) query_value[t.ap] = t.value;
  order.assign(terms.begin(), terms.end());
  std::sort(order.begin(), order.end(),
            [](const Term& a, const Term& b) { return a.value > b.value || (a.value == b.value && a.ap < b.ap); });
  weight_left.assign(order.size() + 1, 0.0);  // weight_left[j]: the query's weight on order[j ..]
  for (size_t j = order.size(); j-- > 0;) weight_left[j] = weight_left[j + 1] + order[j].value;
  met.clear();

  const size_t k = std::min(static_cast<size_t>(options.k), n);
  std::vector<Neighbour>& heap = *out;  // a max-heap: the farthest of the nearest so far on top
  heap.clear();
  // A scan of sum B whose M is at most U cannot enter the k nearest when 2 min(U, B) / (Q + B)
  // falls short of `reach`, 1 - d for the k-th nearest so far less the margin (-1 while fewer
  // than k: nothing is hopeless then), that is, for unknown B, when U < `unmet_reach`.
  double reach = -1.0, unmet_reach = -1.0;
  auto hopeless = [&](double bound, double scan_sum) {
    return 2.0 * std::min(bound, scan_sum) < reach * (query_sum + scan_sum);
  };
  auto update_reach = [&]() {
    if (heap.size() < k) return;
    reach = 1.0 - heap.front().distance - kPruneMargin;
    unmet_reach = reach * query_sum / (2.0 - reach);
  };
  auto score = [&](uint32_t s) {
    if (stamp[s] == generation) return;
    stamp[s] = generation;
    const Neighbour candidate{Distance(s, query_value, query_sum), s};
    if (heap.size() < k) {
      heap.push_back(candidate);
      std::push_heap(heap.begin(), heap.end());
    } else if (candidate < heap.front()) {
      std::pop_heap(heap.begin(), heap.end());
      heap.back() = candidate;
      std::push_heap(heap.begin(), heap.end());
    }
    update_reach();
  };
  // Scores the k scans met with the largest M so far: the likely nearest, whose distances let the
  // bounds prune the rest.
  auto score_leaders = [&]() {
    leaders.clear();
    auto greater = [](const auto& x, const auto& y) { return x > y; };
    for (uint32_t s : met) {
      if (leaders.size() < k) {
        leaders.emplace_back(partial[s], s);
        std::push_heap(leaders.begin(), leaders.end(), greater);
      } else if (partial[s] > leaders.front().first) {
        std::pop_heap(leaders.begin(), leaders.end(), greater);
        leaders.back() = {partial[s], s};
        std::push_heap(leaders.begin(), leaders.end(), greater);
      }
    }
    for (const auto& leader : leaders) score(leader.second);
  };

  // First a few scans likely near: those that heard the strongest access point as loud as the
  // query did, or nearest to it. Their distances let the bounds prune from the first postings on.
  if (!order.empty()) {
    const uint32_t ap = order[0].ap;
    const float* first = posting_values.data() + ap_offsets[ap];
    const float* last = posting_values.data() + ap_offsets[ap + 1];
    const double q = order[0].value;
    const float* mid = std::partition_point(first, last, [&](float b) { return b > q; });
    const float* from = mid - std::min<ptrdiff_t>(static_cast<ptrdiff_t>(k + 1) / 2, mid - first);
    const float* to = std::min(last, from + static_cast<ptrdiff_t>(k));
    for (const float* b = from; b != to; ++b) score(posting_scans[static_cast<size_t>(b - posting_values.data())]);
  }
  double unvisited = 0.0;  // the most that the postings cut short can add to a scan's M
  size_t visited = 0;      // the access points order[0 .. visited) have been visited
  for (; visited < order.size(); ++visited) {
    // A scan not met yet shares at most the access points from here on and the cut-short postings.
    if (unvisited + weight_left[visited] < unmet_reach) break;
    const double q = order[visited].value;
    const double after = unvisited + weight_left[visited + 1];
    const uint32_t ap = order[visited].ap;
    // The postings whose min(q, b) + after reaches unmet_reach: a prefix, the values descending.
    const float* first = posting_values.data() + ap_offsets[ap];
    const float* last = posting_values.data() + ap_offsets[ap + 1];
    const double need = unmet_reach - after;
    const float* cut = need > q ? first
                                : std::partition_point(first, last, [&](float b) { return !(b < need); });
    if (cut != last) unvisited += std::min(q, static_cast<double>(*cut));
    for (const float* b = first; b != cut; ++b) {
      const uint32_t s = posting_scans[static_cast<size_t>(b - posting_values.data())];
      if (partial[s] == 0.0) met.push_back(s);
      partial[s] += std::min(q, static_cast<double>(*b));
    }
    if (visited == 0) score_leaders();
  }
  // Every scan that can still enter the k nearest has been met; score those whose bound allows.
  const double rest = unvisited + weight_left[visited];
  for (uint32_t s : met) {
    if (!hopeless(partial[s] + rest, scan_sums[s])) score(s);
    partial[s] = 0.0;
  }
  for (const Term& t : terms) query_value[t.ap] = 0.0;
  // Fewer than k scans share an access point (nothing was pruned then): the first scans that share
  // none complete the k, at distance 1.
  for (uint32_t s = 0; s < n && heap.size() < k; ++s) {
    if (stamp[s] != generation) {
      heap.push_back(Neighbour{1.0, s});
      std::push_heap(heap.begin(), heap.end());
    }
  }
  std::sort_heap(heap.begin(), heap.end());
}

Status KnnLocalizer::Impl::Search(const std::vector<Reading>& readings, std::vector<Neighbour>* nearest,
                                  std::vector<double>* weights, int32_t* unknown) const {
  thread_local std::vector<Term> terms;
  FABLOC_RETURN_IF_ERROR(Terms(readings, &terms, unknown));
  double query_sum = 0.0;
  for (const Term& t : terms) query_sum += t.value;
  Nearest(terms, query_sum, nearest);
  weights->resize(nearest->size());
  for (size_t i = 0; i < nearest->size(); ++i) (*weights)[i] = 1.0 / ((*nearest)[i].distance + 1e-6);
  return Status::Ok();
}

StatusOr<std::vector<KnnNeighbour>> KnnLocalizer::Neighbours(const std::vector<Reading>& readings) const {
  std::vector<Neighbour> nearest;
  std::vector<double> weights;
  int32_t unknown = 0;
  FABLOC_RETURN_IF_ERROR(impl_->Search(readings, &nearest, &weights, &unknown));
  std::vector<KnnNeighbour> out(nearest.size());
  for (size_t i = 0; i < nearest.size(); ++i) out[i] = KnnNeighbour{nearest[i].scan, nearest[i].distance, weights[i]};
  return out;
}

StatusOr<KnnAnswer> KnnLocalizer::Localize(const std::vector<Reading>& readings) const {
  const Impl& m = *impl_;
  thread_local std::vector<Neighbour> nearest;
  thread_local std::vector<double> weights;
  KnnAnswer answer;
  FABLOC_RETURN_IF_ERROR(m.Search(readings, &nearest, &weights, &answer.unknown_bssids));
  double distance_sum = 0.0;
  for (const Neighbour& n : nearest) distance_sum += n.distance;
  answer.mean_distance = nearest.empty() ? 1.0 : distance_sum / static_cast<double>(nearest.size());
  int32_t building = WeightedVote(nearest, weights, [&](uint32_t s) {
    return std::make_pair(true, m.locations[s].building);
  });
  int32_t floor = WeightedVote(nearest, weights, [&](uint32_t s) {
    return std::make_pair(m.locations[s].building == building, m.locations[s].floor);
  });
  double wx = 0.0, wy = 0.0, wsum = 0.0, building_weight = 0.0;
  for (size_t i = 0; i < nearest.size(); ++i) {
    const Location& loc = m.locations[nearest[i].scan];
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

}  // namespace fabloc
