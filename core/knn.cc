// Weighted kNN fingerprinting with powed RSSI and Sorensen distance; see knn.h.
//
// The database is an inverted index: per access point, the (scan, powed value) pairs of the scans
// that heard it. With a query q and a database scan b (sums Sq and Sb),
//   sum_i |q_i - b_i| = Sq + Sb + sum_{i heard by both} (|q_i - b_i| - q_i - b_i),
// so a query touches only the postings of its own access points; scans sharing no access point
// with the query are at distance exactly 1.
#include "core/knn.h"

#include <algorithm>
#include <cmath>
#include <string_view>
#include <utility>

namespace fabloc {
namespace {

struct Posting {
  uint32_t scan;
  float value;
};

struct Neighbour {
  double distance;
  uint32_t scan;
  bool operator<(const Neighbour& o) const {
    return distance < o.distance || (distance == o.distance && scan < o.scan);
  }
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
  std::vector<std::pair<int32_t, double>> totals;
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
  std::vector<std::vector<Posting>> postings;  // per access point
  std::vector<double> scan_sums;               // sum of powed values per scan
  std::vector<Location> locations;             // per scan

  double Powed(double rssi_dbm) const { return PowedRssi(rssi_dbm, options.min_rssi_dbm, options.beta); }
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
  for (size_t i = 0; i < scans.size(); ++i) {
    FABLOC_RETURN_IF_ERROR(ValidateReadings(scans[i].readings, "kNN training scan " + std::to_string(i)));
  }

  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->vocabulary = VocabularyFromScans(scans);
  impl->postings.resize(impl->vocabulary.size());
  impl->scan_sums.assign(scans.size(), 0.0);
  impl->locations.reserve(scans.size());
  for (size_t s = 0; s < scans.size(); ++s) {
    for (const Reading& r : scans[s].readings) {
      float value = static_cast<float>(impl->Powed(r.rssi_dbm));
      impl->postings[static_cast<size_t>(impl->vocabulary.Find(r.bssid))].push_back(
          Posting{static_cast<uint32_t>(s), value});
      impl->scan_sums[s] += value;
    }
    impl->locations.push_back(scans[s].location);
  }
  return std::unique_ptr<KnnLocalizer>(new KnnLocalizer(std::move(impl)));
}

StatusOr<KnnAnswer> KnnLocalizer::Localize(const std::vector<Reading>& readings) const {
  const Impl& m = *impl_;
  FABLOC_RETURN_IF_ERROR(ValidateReadings(readings, "scan"));
  KnnAnswer answer;
  std::vector<std::pair<int32_t, double>> query;  // (access point, powed value)
  query.reserve(readings.size());
  double query_sum = 0.0;
  for (const Reading& r : readings) {
    int32_t ap = m.vocabulary.Find(r.bssid);
    if (ap < 0) {
      ++answer.unknown_bssids;
      continue;
    }
    double value = m.Powed(r.rssi_dbm);
    query.emplace_back(ap, value);
    query_sum += value;
  }
  if (query.empty()) {
    return Status::InvalidArgument("scan: none of its " + std::to_string(readings.size()) +
                                   " BSSIDs is known to the site");
  }

  // Per-thread scratch, left zeroed after every query.
  thread_local std::vector<double> overlap;
  thread_local std::vector<uint32_t> touched;
  const size_t n = m.locations.size();
  if (overlap.size() < n) overlap.resize(n, 0.0);
  touched.clear();
  for (const auto& [ap, q] : query) {
    for (const Posting& p : m.postings[static_cast<size_t>(ap)]) {
      double b = p.value;
      if (overlap[p.scan] == 0.0) touched.push_back(p.scan);
      // Always negative (q, b > 0), so a touched scan never reads as untouched.
      overlap[p.scan] += std::abs(q - b) - q - b;
    }
  }
  const size_t k = std::min(static_cast<size_t>(m.options.k), n);
  std::vector<Neighbour> candidates;
  candidates.reserve(std::max(touched.size(), k));
  for (uint32_t s : touched) {
    double total = query_sum + m.scan_sums[s];
    candidates.push_back(Neighbour{(total + overlap[s]) / total, s});
  }
  for (uint32_t s = 0; s < n && candidates.size() < k; ++s) {
    if (overlap[s] == 0.0) candidates.push_back(Neighbour{1.0, s});
  }
  for (uint32_t s : touched) overlap[s] = 0.0;
  std::partial_sort(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(k), candidates.end());
  candidates.resize(k);

  std::vector<double> weights(k);
  double distance_sum = 0.0;
  for (size_t i = 0; i < k; ++i) {
    weights[i] = 1.0 / (candidates[i].distance + 1e-6);
    distance_sum += candidates[i].distance;
  }
  answer.mean_distance = distance_sum / static_cast<double>(k);
  int32_t building = WeightedVote(candidates, weights, [&](uint32_t s) {
    return std::make_pair(true, m.locations[s].building);
  });
  int32_t floor = WeightedVote(candidates, weights, [&](uint32_t s) {
    return std::make_pair(m.locations[s].building == building, m.locations[s].floor);
  });
  double wx = 0.0, wy = 0.0, wsum = 0.0, building_weight = 0.0;
  for (size_t i = 0; i < k; ++i) {
    const Location& loc = m.locations[candidates[i].scan];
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
