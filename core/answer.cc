// Turning place log-likelihoods into an answer; see answer.h.
#include "core/answer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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

// The building of `voters` (the nearest places, as (-distance, place)), each voting with weight
// 1 / (distance + 1e-6). Ties go to the smaller id; `share` receives the winner's fraction.
int32_t TallyVote(const PlaceDatabase& places, const std::vector<std::pair<double, uint32_t>>& voters,
                  double* share) {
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

int32_t VoteBuilding(const PlaceDatabase& places, const std::vector<double>& distances, double* share) {
  thread_local std::vector<std::pair<double, uint32_t>> voters;  // (-distance, place)
  voters.clear();
  for (uint32_t p = 0; p < distances.size(); ++p) {
    // Places come in increasing order, so a tie with the last voter loses anyway.
    if (voters.size() < kBuildingVoters || -distances[p] > voters.back().first) {
      KeepLargest(&voters, kBuildingVoters, -distances[p], p);
    }
  }
  return TallyVote(places, voters, share);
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

// The largest of x[0, n) (n > 0), reduced in independent lanes: one dependent max per element
// would pay its full latency. Out of line, so the lanes stay in registers (inlined into a caller
// that calls exp(), GCC kept the running maximum in memory).
[[gnu::noinline]] double Largest(const double* x, size_t n) {
  size_t i = 0;
  double best = x[0];
#if defined(__SSE2__)
  // maxpd(a, b) is exactly a > b ? a : b, lane by lane; GCC does not vectorize that reduction itself.
  if (n >= 8) {
    __m128d lane[4];
    for (int j = 0; j < 4; ++j) lane[j] = _mm_loadu_pd(x + 2 * j);
    for (i = 8; i + 8 <= n; i += 8) {
      for (int j = 0; j < 4; ++j) lane[j] = _mm_max_pd(_mm_loadu_pd(x + i + 2 * j), lane[j]);
    }
    const __m128d m = _mm_max_pd(_mm_max_pd(lane[0], lane[1]), _mm_max_pd(lane[2], lane[3]));
    best = std::max(_mm_cvtsd_f64(m), _mm_cvtsd_f64(_mm_unpackhi_pd(m, m)));
  }
#endif
  double lane[4] = {best, best, best, best};
  for (; i + 4 <= n; i += 4) {
    for (int j = 0; j < 4; ++j) lane[j] = x[i + j] > lane[j] ? x[i + j] : lane[j];
  }
  for (; i < n; ++i) lane[0] = x[i] > lane[0] ? x[i] : lane[0];
  return std::max(std::max(lane[0], lane[1]), std::max(lane[2], lane[3]));
}

// LogWeights over the visited places only: out[i] for place visited[i] at distance[i].
double VisitedLogWeights(const double* ll, double top, double t, const uint32_t* visited, const double* distance,
                         double lambda, const Location* location, int32_t building, size_t m, double* out) {
  constexpr double kNone = -std::numeric_limits<double>::infinity();
  if (m == 0) return kNone;
  for (size_t i = 0; i < m; ++i) {
    const uint32_t p = visited[i];
    const double lw = t * (ll[p] - top) - lambda * distance[i];
    out[i] = location[p].building == building ? lw : kNone;
  }
  return Largest(out, m);
}

// Blocks of this many places: their maxima find the best place, then let the posterior sum skip
// the blocks that hold no place near it (places come grouped by floor, so most blocks).
constexpr uint32_t kBlock = 256;

// The first largest of x[0, n) (n > 0), as std::max_element finds it; `block_max` receives the
// largest of each block.
uint32_t FirstLargest(const double* x, uint32_t n, std::vector<double>* block_max) {
  block_max->clear();
  double best = x[0];
  uint32_t best_block = 0;
  for (uint32_t begin = 0; begin < n; begin += kBlock) {
    const double m = Largest(x + begin, std::min(n - begin, kBlock));
    block_max->push_back(m);
    if (m > best) best = m, best_block = begin;
  }
  uint32_t p = best_block;
  while (p + 1 < n && !(x[p] == best)) ++p;  // bounded: a NaN maximum must not run off the end
  return p;
}

// The part every answer shares: the best place, the posterior over known places and the new-place
// probability.
struct KnownPosterior {
  uint32_t best = 0;
  double top = 0.0;
  double sum = 0.0;  // sum of exp(ll - top) over the places within kCutoffNats of the best
};

// The new-place hypothesis's log-likelihood: the mean likelihood of the samples, leaving out those
// taken on the best place's floor within options.new_place_exclusion_m of it. The samples are
// scans held apart from the places but taken where places were too; a scan from a mapped area
// matches the ones taken beside it as well as its places, so those would make every mapped scan
// look new. Without sample locations (older model files), the mean over all samples.
double NewPlaceLogLikelihood(const PlaceDatabase& places, const std::vector<double>& ll, uint32_t best,
                             const AnswerOptions& options) {
  const uint32_t n = places.num_places();
  const std::vector<Location>& at = places.sample_locations();
  if (at.empty() || !(options.new_place_exclusion_m > 0.0)) return LogMeanExp(ll.data() + n, ll.data() + ll.size());
  thread_local std::vector<double> kept;
  kept.clear();
  const Location& here = places.location(best);
  const double r2 = options.new_place_exclusion_m * options.new_place_exclusion_m;
  for (size_t s = 0; s < at.size(); ++s) {
    const double dx = at[s].x - here.x, dy = at[s].y - here.y;
    const bool beside = at[s].building == here.building && at[s].floor == here.floor && dx * dx + dy * dy <= r2;
    if (!beside) kept.push_back(ll[n + s]);
  }
  return LogMeanExp(kept.data(), kept.data() + kept.size());
}

KnownPosterior PosteriorOverKnown(const PlaceDatabase& places, const std::vector<double>& ll,
                                  const AnswerOptions& options, LocalizeResult* result) {
  const uint32_t n = places.num_places();
  KnownPosterior post;
  const double* known = ll.data();
  thread_local std::vector<double> block_max;
  post.best = FirstLargest(known, n, &block_max);
  post.top = known[post.best];
  // The few places near the best first, without a branch per place, then their terms in order.
  thread_local std::vector<uint32_t> near;
  near.resize(n);
  uint32_t* near_place = near.data();
  uint32_t count = 0;
  const double floor = post.top - kCutoffNats;
  for (uint32_t b = 0; b < block_max.size(); ++b) {
    if (!(block_max[b] > floor)) continue;
    const uint32_t end = std::min(n, (b + 1) * kBlock);
    for (uint32_t p = b * kBlock; p < end; ++p) {
      near_place[count] = p;
      count += known[p] > floor ? 1 : 0;
    }
  }
  for (uint32_t i = 0; i < count; ++i) post.sum += std::exp(known[near_place[i]] - post.top);
  const double log_known_mean = post.top + std::log(post.sum) - std::log(static_cast<double>(n));
  const double log_new = NewPlaceLogLikelihood(places, ll, post.best, options);
  if (std::isfinite(log_new) && options.new_place_prior > 0.0) {
    const double a = std::log(options.new_place_prior) + log_new;
    const double b = std::log1p(-options.new_place_prior) + log_known_mean;
    result->new_place_probability = 1.0 / (1.0 + std::exp(b - a));
  }
  return post;
}

// The mass of each (building, floor) over the places that carry weight. A site has a handful of
// floors and neighbouring places share one, so a flat list with a last-hit guess beats a map.
class FloorMass {
 public:
  FloorMass() : floors_(Floors()), mass_(Masses()) {
    floors_.clear();
    mass_.clear();
  }
  void Add(const Location& loc, double w) {
    const std::pair<int32_t, int32_t> key{loc.building, loc.floor};
    if (guess_ >= floors_.size() || floors_[guess_] != key) {
      guess_ = static_cast<size_t>(std::find(floors_.begin(), floors_.end(), key) - floors_.begin());
      if (guess_ == floors_.size()) floors_.push_back(key), mass_.push_back(0.0);
    }
    mass_[guess_] += w;
    total_ += w;
  }
  double total() const { return total_; }

  // The building with the most mass; ties go to the smaller id, so the answer does not depend on
  // the order places were met in.
  int32_t HeaviestBuilding() const {
    std::vector<std::pair<int32_t, double>> building_mass;
    for (size_t f = 0; f < floors_.size(); ++f) {
      auto it = std::find_if(building_mass.begin(), building_mass.end(),
                             [&](const auto& b) { return b.first == floors_[f].first; });
      if (it == building_mass.end()) {
        building_mass.emplace_back(floors_[f].first, mass_[f]);
      } else {
        it->second += mass_[f];
      }
    }
    if (building_mass.empty()) return 0;  // no place carries weight (e.g. every likelihood -inf)
    std::sort(building_mass.begin(), building_mass.end());
    int32_t building = building_mass.front().first;
    double building_weight = building_mass.front().second;
    for (const auto& [id, mass] : building_mass) {
      if (mass > building_weight) building = id, building_weight = mass;
    }
    return building;
  }

  // The floor with the most mass within `building` (ties to the smaller id), and that mass.
  int32_t HeaviestFloor(int32_t building, double* weight) const {
    int32_t floor = 0;
    *weight = -1.0;
    for (size_t f = 0; f < floors_.size(); ++f) {
      if (floors_[f].first != building) continue;
      if (mass_[f] > *weight || (mass_[f] == *weight && floors_[f].second < floor)) {
        floor = floors_[f].second, *weight = mass_[f];
      }
    }
    return floor;
  }

 private:
  // Per-thread storage, reused across answers; one FloorMass lives at a time per thread. Held by
  // reference: each access to a thread_local object goes through its initialization check.
  static std::vector<std::pair<int32_t, int32_t>>& Floors() {
    thread_local std::vector<std::pair<int32_t, int32_t>> floors;
    return floors;
  }
  static std::vector<double>& Masses() {
    thread_local std::vector<double> mass;
    return mass;
  }
  std::vector<std::pair<int32_t, int32_t>>& floors_;
  std::vector<double>& mass_;
  size_t guess_ = 0;
  double total_ = 0.0;
};

// The posterior answer's position, the weighted mean of `nearest` ((log-weight, place), heaviest
// first), and its accuracy radius, looked up by the weighted RMS distance of those places from it.
void SetPosition(const std::vector<std::pair<double, uint32_t>>& nearest, const Location* location,
                 int32_t building, int32_t floor, const AnswerOptions& options, LocalizeResult* result,
                 double* spread_m) {
  double wx = 0.0, wy = 0.0, wxx = 0.0, wyy = 0.0, wsum = 0.0;
  for (const auto& [lw, p] : nearest) {
    const double w = std::exp(lw - nearest.front().first);
    wx += w * location[p].x;
    wy += w * location[p].y;
    wsum += w;
  }
  const double mx = wx / wsum, my = wy / wsum;
  for (const auto& [lw, p] : nearest) {
    const double w = std::exp(lw - nearest.front().first);
    const double dx = location[p].x - mx, dy = location[p].y - my;
    wxx += w * dx * dx;
    wyy += w * dy * dy;
  }
  const double spread = std::sqrt((wxx + wyy) / wsum);
  result->location = Location{building, floor, mx, my};
  result->accuracy_m = options.accuracy.Radius(spread);
  if (spread_m) *spread_m = spread;
}

void AddTopMatches(const PlaceDatabase& places, const std::vector<double>& ll, const KnownPosterior& post,
                   int top_k, LocalizeResult* result) {
  if (top_k <= 0) return;
  const uint32_t n = places.num_places();
  const double* known = ll.data();
  const uint32_t k = std::min<uint32_t>(static_cast<uint32_t>(top_k), n);
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::partial_sort(order.begin(), order.begin() + k, order.end(), [&](uint32_t a, uint32_t b) {
    return known[a] > known[b] || (known[a] == known[b] && a < b);
  });
  for (uint32_t r = 0; r < k; ++r) {
    const uint32_t p = order[r];
    const double prob = known[p] > post.top - kCutoffNats ? std::exp(known[p] - post.top) / post.sum : 0.0;
    result->matches.push_back(PlaceMatch{p, prob, known[p], places.location(p)});
  }
}

}  // namespace

LocalizeResult MakeAnswer(const PlaceDatabase& places, const std::vector<double>& ll,
                          const std::vector<double>& distances, AnswerMode mode, const AnswerOptions& options,
                          int top_k, double* spread_m) {
  LocalizeResult result;
  const uint32_t n = places.num_places();
  if (n == 0) return result;
  const KnownPosterior post = PosteriorOverKnown(places, ll, options, &result);
  const double* known = ll.data();
  const double top = post.top;

  if (mode == AnswerMode::kTop1) {
    result.location = places.location(post.best);
    result.confidence = 1.0 / post.sum;
    result.accuracy_m = options.top1_accuracy.Radius(0.0);
    if (spread_m) *spread_m = 0.0;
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
    // or anywhere without a vote).
    FloorMass mass;
    const double cutoff = heaviest - kTemperedCutoff;
    for (uint32_t p = 0; p < n; ++p) {
      if (log_weight[p] > cutoff) mass.Add(location[p], std::exp(log_weight[p] - heaviest));
    }
    // Without a vote: the building with the most mass; then the floor with the most mass in it.
    if (!fused) building = mass.HeaviestBuilding();
    double floor_weight = 0.0;
    const int32_t floor = mass.HeaviestFloor(building, &floor_weight);
    result.confidence = building_share * floor_weight / mass.total();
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
    SetPosition(nearest, location, building, floor, options, &result, spread_m);
  }
  AddTopMatches(places, ll, post, top_k, &result);
  return result;
}

// The fused posterior over the places sharing an access point with the query. Every other place is
// at distance 1, so its log-weight t * (ll - top) - lambda is at most -lambda (ll <= top), and its
// position log-weight at most -lambda too: when the places visited prove that bound too light to
// count (below the cutoff, or below the position's last kept place), the answer is the one
// MakeAnswer gives over all places, term for term in the same order. Otherwise it is MakeAnswer's.
LocalizeResult MakeFastAnswer(const PlaceDatabase& places, const std::vector<double>& ll,
                              const FingerprintMatches* matches, AnswerMode mode, const AnswerOptions& options,
                              int top_k, double* spread_m) {
  const uint32_t n = places.num_places();
  const bool fused = mode == AnswerMode::kPosterior && matches != nullptr && options.fingerprint_weight > 0.0;
  if (!fused || n == 0) return MakeAnswer(places, ll, {}, mode, options, top_k, spread_m);
  auto everywhere = [&] {
    thread_local std::vector<double> distances;
    distances.assign(n, 1.0);
    for (size_t i = 0; i < matches->places.size(); ++i) distances[matches->places[i]] = matches->distances[i];
    return MakeAnswer(places, ll, distances, mode, options, top_k, spread_m);
  };
  // The bounds on unvisited places below need positive temperatures.
  if (!(options.temperature > 0.0 && options.position_temperature > 0.0)) return everywhere();

  LocalizeResult result;
  const KnownPosterior post = PosteriorOverKnown(places, ll, options, &result);
  const double* known = ll.data();
  const double top = post.top;
  const double t = options.temperature, tp = options.position_temperature, lambda = options.fingerprint_weight;
  const uint32_t* visited = matches->places.data();
  const double* distance = matches->distances.data();
  const size_t m = matches->places.size();
  const Location* location = places.locations().data();

  // The vote: the nearest visited places, then unvisited ones (distance 1) in increasing order
  // while they can still enter.
  thread_local std::vector<std::pair<double, uint32_t>> voters;  // (-distance, place)
  voters.clear();
  double last_voter = std::numeric_limits<double>::infinity();  // the farthest voter's distance once full
  for (size_t i = 0; i < m; ++i) {
    // Visited places come in increasing order, so a tie with the last voter loses anyway.
    if (distance[i] < last_voter) {
      KeepLargest(&voters, kBuildingVoters, -distance[i], visited[i]);
      if (voters.size() == kBuildingVoters) last_voter = -voters.back().first;
    }
  }
  if (voters.size() < kBuildingVoters || voters.back().first <= -1.0) {
    size_t i = 0;
    for (uint32_t p = 0; p < n; ++p) {
      if (i < m && visited[i] == p) {
        ++i;
        continue;
      }
      if (voters.size() == kBuildingVoters &&
          !(-1.0 > voters.back().first || (-1.0 == voters.back().first && p < voters.back().second))) {
        break;
      }
      KeepLargest(&voters, kBuildingVoters, -1.0, p);
    }
  }
  double building_share = 1.0;
  const int32_t building = TallyVote(places, voters, &building_share);

  thread_local std::vector<double> log_weights;
  log_weights.resize(m);
  const double* log_weight = log_weights.data();
  const double heaviest =
      VisitedLogWeights(known, top, t, visited, distance, lambda, location, building, m, log_weights.data());
  const double cutoff = heaviest - kTemperedCutoff;
  if (!(-lambda <= cutoff)) return everywhere();

  // The places that carry weight first, without a branch per place, then their weights in order.
  thread_local std::vector<uint32_t> heavy;
  heavy.resize(m);
  uint32_t* heavy_index = heavy.data();
  size_t count = 0;
  for (size_t i = 0; i < m; ++i) {
    heavy_index[count] = static_cast<uint32_t>(i);
    count += log_weight[i] > cutoff ? 1 : 0;
  }
  FloorMass mass;
  for (size_t c = 0; c < count; ++c) {
    const uint32_t i = heavy_index[c];
    mass.Add(location[visited[i]], std::exp(log_weight[i] - heaviest));
  }
  double floor_weight = 0.0;
  const int32_t floor = mass.HeaviestFloor(building, &floor_weight);
  result.confidence = building_share * floor_weight / mass.total();

  thread_local std::vector<std::pair<double, uint32_t>> nearest;  // (log-weight, place)
  nearest.clear();
  const size_t keep = static_cast<size_t>(std::max(1, options.position_places));
  double last_kept = -std::numeric_limits<double>::infinity();  // once `keep` are kept
  for (size_t i = 0; i < m; ++i) {
    const uint32_t p = visited[i];
    if (location[p].building != building || location[p].floor != floor) continue;
    const double lw = tp * (known[p] - top) - lambda * distance[i];
    if (nearest.size() < keep || lw > last_kept) {
      KeepLargest(&nearest, keep, lw, p);
      if (nearest.size() == keep) last_kept = nearest.back().first;
    }
  }
  if (nearest.size() < keep || !(nearest.back().first > -lambda)) return everywhere();
  SetPosition(nearest, location, building, floor, options, &result, spread_m);
  AddTopMatches(places, ll, post, top_k, &result);
  return result;
}

// The position weights of the posterior answer: tp * (ll - top) - lambda * distance, where every
// place not in `matches` is at distance 1. Unvisited places are scanned only when they can still
// enter the kept set (the last kept weight is at or below their bound, -lambda).
void CollectPlaceEvidence(const PlaceDatabase& places, const std::vector<double>& ll,
                          const FingerprintMatches* matches, const AnswerOptions& options, size_t max_places,
                          std::vector<PlaceEvidence>* out) {
  out->clear();
  const uint32_t n = places.num_places();
  if (n == 0 || max_places == 0) return;
  const double* known = ll.data();
  const double top = *std::max_element(known, known + n);
  if (!std::isfinite(top)) return;
  const double tp = options.position_temperature;
  const bool fused = matches != nullptr && options.fingerprint_weight > 0.0;
  const double lambda = fused ? options.fingerprint_weight : 0.0;
  thread_local std::vector<std::pair<double, uint32_t>> kept;  // (log-weight, place)
  kept.clear();
  size_t visited_count = 0;
  if (fused) {
    visited_count = matches->places.size();
    for (size_t i = 0; i < visited_count; ++i) {
      const uint32_t p = matches->places[i];
      const double lw = tp * (known[p] - top) - lambda * matches->distances[i];
      if (kept.size() < max_places || lw > kept.back().first) KeepLargest(&kept, max_places, lw, p);
    }
  }
  if (!fused || kept.size() < max_places || kept.back().first <= -lambda) {
    size_t i = 0;
    for (uint32_t p = 0; p < n; ++p) {
      if (i < visited_count && matches->places[i] == p) {
        ++i;
        continue;
      }
      const double lw = tp * (known[p] - top) - lambda;
      if (!std::isfinite(lw)) continue;
      if (kept.size() < max_places || lw > kept.back().first) KeepLargest(&kept, max_places, lw, p);
    }
  }
  out->reserve(kept.size());
  for (const auto& [lw, p] : kept) out->push_back(PlaceEvidence{p, lw});
}

}  // namespace fabloc
