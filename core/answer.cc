// Turning place log-likelihoods into an answer; see answer.h.
#include "core/answer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>

namespace fabloc {
namespace {

// Places more than this many nats below the best weigh less than e^-40 and are skipped.
constexpr double kCutoffNats = 40.0;
// Posterior-answer weights below e^-15 of the heaviest are skipped: even all of a large site's
// places at that weight (10^4 x 3e-7) add a fraction of a percent of the heaviest place.
constexpr double kTemperedCutoff = 15.0;

double LogMeanExp(const double* begin, const double* end) {
  if (begin == end) return -std::numeric_limits<double>::infinity();
  double m = *std::max_element(begin, end);
  double sum = 0.0;
  for (const double* p = begin; p != end; ++p) {
    if (*p > m - kCutoffNats) sum += std::exp(*p - m);
  }
  return m + std::log(sum / static_cast<double>(end - begin));
}

// Keeps `best` (at most k entries) the k largest (key, place) pairs seen so far, largest first; ties
// go to the smaller place. Most candidates lose to the current last and cost one comparison.
void KeepLargest(std::vector<std::pair<double, uint32_t>>* best, size_t k, double key, uint32_t place) {
  auto before = [](const std::pair<double, uint32_t>& a, const std::pair<double, uint32_t>& b) {
    return a.first > b.first || (a.first == b.first && a.second < b.second);
  };
  const std::pair<double, uint32_t> candidate{key, place};
  if (best->size() == k && !before(candidate, best->back())) return;
  if (best->size() < k) best->push_back(candidate);
  size_t slot = best->size() - 1;
  while (slot > 0 && before(candidate, (*best)[slot - 1])) {
    (*best)[slot] = (*best)[slot - 1];
    --slot;
  }
  (*best)[slot] = candidate;
}

// The building of the kBuildingVoters places nearest in fingerprint distance, each voting with
// weight 1 / (distance + 1e-6) as in the kNN baseline (knn.h); ties go to the smaller id. `share`
// receives the winner's fraction of the vote.
constexpr size_t kBuildingVoters = 11;

int32_t VoteBuilding(const PlaceDatabase& places, const std::vector<double>& distances, double* share) {
  thread_local std::vector<std::pair<double, uint32_t>> voters;  // (-distance, place)
  voters.clear();
  for (uint32_t p = 0; p < distances.size(); ++p) {
    // Places come in increasing order, so a tie with the last voter loses anyway.
    if (voters.size() < kBuildingVoters || -distances[p] > voters.back().first) {
      KeepLargest(&voters, kBuildingVoters, -distances[p], p);
    }
  }
  const size_t count = voters.size();
  std::pair<int32_t, double> tally[kBuildingVoters];
  size_t buildings = 0;
  double all = 0.0;
  for (size_t v = 0; v < count; ++v) {
    const int32_t b = places.location(voters[v].second).building;
    const double w = 1.0 / (-voters[v].first + 1e-6);
    size_t i = 0;
    while (i < buildings && tally[i].first != b) ++i;
    if (i == buildings) tally[buildings++] = {b, 0.0};
    tally[i].second += w;
    all += w;
  }
  size_t best = 0;
  for (size_t i = 1; i < buildings; ++i) {
    if (tally[i].second > tally[best].second ||
        (tally[i].second == tally[best].second && tally[i].first < tally[best].first)) {
      best = i;
    }
  }
  *share = tally[best].second / all;
  return tally[best].first;
}

// The posterior answer's log-weights t * (ll - top) - lambda * distance into `out` (no distance
// term without `distances`; -inf outside `*building` when one is given), and the largest of them.
// Branch-free, so the loop stays in registers whatever order the buildings' places come in.
double LogWeights(const double* ll, double top, double t, const double* distances, double lambda,
                  const Location* location, const int32_t* building, uint32_t n, double* out) {
  constexpr double kNone = -std::numeric_limits<double>::infinity();
  for (uint32_t p = 0; p < n; ++p) {
    const double lw = t * (ll[p] - top) - (distances ? lambda * distances[p] : 0.0);
    out[p] = !building || location[p].building == *building ? lw : kNone;
  }
  // A separate reduction: folded into the loop above, the running maximum lived in memory.
  return *std::max_element(out, out + n);
}

}  // namespace

LocalizeResult MakeAnswer(const PlaceDatabase& places, const std::vector<double>& ll,
                          const std::vector<double>& distances, AnswerMode mode, const AnswerOptions& options,
                          int top_k) {
  LocalizeResult result;
  const uint32_t n = places.num_places();
  if (n == 0) return result;
  const double* known = ll.data();
  const uint32_t best = static_cast<uint32_t>(std::max_element(known, known + n) - known);
  const double top = known[best];

  // Posterior over known places (exact), and the new-place hypothesis against their mean.
  double posterior_sum = 0.0;
  for (uint32_t p = 0; p < n; ++p) {
    if (known[p] > top - kCutoffNats) posterior_sum += std::exp(known[p] - top);
  }
  const double log_known_mean = top + std::log(posterior_sum) - std::log(static_cast<double>(n));
  const double log_new = LogMeanExp(ll.data() + n, ll.data() + ll.size());
  if (std::isfinite(log_new) && options.new_place_prior > 0.0) {
    const double a = std::log(options.new_place_prior) + log_new;
    const double b = std::log1p(-options.new_place_prior) + log_known_mean;
    result.new_place_probability = 1.0 / (1.0 + std::exp(b - a));
  }

  if (mode == AnswerMode::kTop1) {
    result.location = places.location(best);
    result.confidence = 1.0 / posterior_sum;
  } else {
    const double t = options.temperature;
    const bool fused = distances.size() == n && options.fingerprint_weight > 0.0;
    const double lambda = fused ? options.fingerprint_weight : 0.0;
    thread_local std::vector<double> log_weights;
    log_weights.resize(n);
    double* log_weight = log_weights.data();
    const Location* location = places.locations().data();

    // With fingerprint evidence the building is the kNN baseline's vote among the places nearest in
    // fingerprint distance: a low temperature spreads the weight over many places, and a big
    // building's many weak matches must not outvote a small building's few strong ones.
    int32_t building = 0;
    double building_share = 1.0;
    if (fused) building = VoteBuilding(places, distances, &building_share);
    const double heaviest = LogWeights(known, top, t, fused ? distances.data() : nullptr, lambda, location,
                                       fused ? &building : nullptr, n, log_weight);

    // The mass of each (building, floor) over the places that carry weight (in the voted building,
    // or anywhere without a vote). A site has a handful of floors and neighbouring places share
    // one, so a flat list with a last-hit guess beats a map.
    thread_local std::vector<std::pair<int32_t, int32_t>> floors;
    thread_local std::vector<double> floor_mass;
    floors.clear();
    floor_mass.clear();
    const double cutoff = heaviest - kTemperedCutoff;
    size_t guess = 0;
    double total = 0.0;
    for (uint32_t p = 0; p < n; ++p) {
      if (log_weight[p] <= cutoff) continue;
      const Location& loc = location[p];
      const double w = std::exp(log_weight[p] - heaviest);
      const std::pair<int32_t, int32_t> key{loc.building, loc.floor};
      if (guess >= floors.size() || floors[guess] != key) {
        guess = static_cast<size_t>(std::find(floors.begin(), floors.end(), key) - floors.begin());
        if (guess == floors.size()) floors.push_back(key), floor_mass.push_back(0.0);
      }
      floor_mass[guess] += w;
      total += w;
    }
    // Without a vote: the building with the most mass. Ties go to the smaller id, so the answer
    // does not depend on the order places were met in.
    if (!fused) {
      std::vector<std::pair<int32_t, double>> building_mass;
      for (size_t f = 0; f < floors.size(); ++f) {
        auto it = std::find_if(building_mass.begin(), building_mass.end(),
                               [&](const auto& b) { return b.first == floors[f].first; });
        if (it == building_mass.end()) {
          building_mass.emplace_back(floors[f].first, floor_mass[f]);
        } else {
          it->second += floor_mass[f];
        }
      }
      std::sort(building_mass.begin(), building_mass.end());
      building = building_mass.front().first;
      double building_weight = building_mass.front().second;
      for (const auto& [id, mass] : building_mass) {
        if (mass > building_weight) building = id, building_weight = mass;
      }
    }
    // Then the floor with the most mass within the building.
    int32_t floor = 0;
    double floor_weight = -1.0;
    for (size_t f = 0; f < floors.size(); ++f) {
      if (floors[f].first != building) continue;
      if (floor_mass[f] > floor_weight || (floor_mass[f] == floor_weight && floors[f].second < floor)) {
        floor = floors[f].second, floor_weight = floor_mass[f];
      }
    }
    result.confidence = building_share * floor_weight / total;
    // The position: the mean of that floor's position_places heaviest places, weighted with the
    // position temperature (sharper than the decision's: the floor is a vote over many places, the
    // position should follow the few best).
    thread_local std::vector<std::pair<double, uint32_t>> nearest;  // (log-weight, place)
    nearest.clear();
    const size_t keep = static_cast<size_t>(std::max(1, options.position_places));
    const double tp = options.position_temperature;
    for (uint32_t p = 0; p < n; ++p) {
      if (location[p].building != building || location[p].floor != floor) continue;
      const double lw = tp * (known[p] - top) - (fused ? lambda * distances[p] : 0.0);
      if (nearest.size() < keep || lw > nearest.back().first) KeepLargest(&nearest, keep, lw, p);
    }
    double wx = 0.0, wy = 0.0, wsum = 0.0;
    for (const auto& [lw, p] : nearest) {
      const double w = std::exp(lw - nearest.front().first);
      wx += w * location[p].x;
      wy += w * location[p].y;
      wsum += w;
    }
    result.location = Location{building, floor, wx / wsum, wy / wsum};
  }

  if (top_k > 0) {
    const uint32_t k = std::min<uint32_t>(static_cast<uint32_t>(top_k), n);
    std::vector<uint32_t> order(n);
    std::iota(order.begin(), order.end(), 0u);
    std::partial_sort(order.begin(), order.begin() + k, order.end(), [&](uint32_t a, uint32_t b) {
      return known[a] > known[b] || (known[a] == known[b] && a < b);
    });
    for (uint32_t r = 0; r < k; ++r) {
      const uint32_t p = order[r];
      const double prob = known[p] > top - kCutoffNats ? std::exp(known[p] - top) / posterior_sum : 0.0;
      result.matches.push_back(PlaceMatch{p, prob, known[p], places.location(p)});
    }
  }
  return result;
}

}  // namespace fabloc
