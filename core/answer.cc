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

#include "core/bounded_exp.h"
#include "core/query_scratch.h"

namespace fabloc {
namespace {

// Grows `v` to at least n elements, never shrinking it: the answer's scratch arrays are written
// before they are read and their sizes vary by query, so a resize to each query's count would
// value-initialize, query after query, the part a smaller query before had cut off.
template <typename T>
void GrowTo(std::vector<T>* v, size_t n) {
  if (v->size() < n) v->resize(n);
}

// Places more than this many nats below the best weigh less than e^-40 and are skipped.
constexpr double kCutoffNats = 40.0;
// Posterior-answer weights below e^-15 of the heaviest are skipped: even all of a large site's
// places at that weight (10^4 x 3e-7) add a fraction of a percent of the heaviest place.
constexpr double kTemperedCutoff = 15.0;

double Largest(const double* x, size_t n);

double LogMeanExp(const double* begin, const double* end) {
  if (begin == end) return -std::numeric_limits<double>::infinity();
  double m = Largest(begin, static_cast<size_t>(end - begin));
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

// The building is the vote of this many places nearest in fingerprint distance, as in the kNN
// baseline (knn.h).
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

// The smallest of `init` and x[0, n), each x[i] taking the place of the running m when x[i] < m
// (so NaNs are passed over, as std::min(m, x[i]) does), reduced in independent lanes as Largest is.
[[gnu::noinline]] double Smallest(const double* x, size_t n, double init) {
  size_t i = 0;
#if defined(__SSE2__)
  // minpd(a, b) is exactly a < b ? a : b, lane by lane.
  __m128d lane[4];
  for (int j = 0; j < 4; ++j) lane[j] = _mm_set1_pd(init);
  for (; i + 8 <= n; i += 8) {
    for (int j = 0; j < 4; ++j) lane[j] = _mm_min_pd(_mm_loadu_pd(x + i + 2 * j), lane[j]);
  }
  const __m128d m = _mm_min_pd(_mm_min_pd(lane[0], lane[1]), _mm_min_pd(lane[2], lane[3]));
  const double low = _mm_cvtsd_f64(m), high = _mm_cvtsd_f64(_mm_unpackhi_pd(m, m));
  init = high < low ? high : low;
#endif
  for (; i < n; ++i) init = x[i] < init ? x[i] : init;
  return init;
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
  const std::vector<double>* block_max = nullptr;  // the largest log-likelihood of each kBlock places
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
  static const QueryScratch<std::vector<double>> kept_slot;
  std::vector<double>& kept = kept_slot.Get();
  kept.resize(at.size());
  double* keep = kept.data();
  size_t count = 0;
  const Location& here = places.location(best);
  const double r2 = options.new_place_exclusion_m * options.new_place_exclusion_m;
  for (size_t s = 0; s < at.size(); ++s) {
    const double dx = at[s].x - here.x, dy = at[s].y - here.y;
    const bool beside = at[s].building == here.building && at[s].floor == here.floor && dx * dx + dy * dy <= r2;
    keep[count] = ll[n + s];
    count += beside ? 0 : 1;
  }
  return LogMeanExp(keep, keep + count);
}

// The best place and, when `with_sum` (top-1's confidence, the top matches' probabilities and
// FAB-MAP's new-place hypothesis need it), the posterior's sum and FAB-MAP's new-place probability.
KnownPosterior PosteriorOverKnown(const PlaceDatabase& places, const std::vector<double>& ll,
                                  const AnswerOptions& options, bool with_sum, LocalizeResult* result) {
  const uint32_t n = places.num_places();
  KnownPosterior post;
  const double* known = ll.data();
  static const QueryScratch<std::vector<double>> block_max_slot;
  std::vector<double>& block_max = block_max_slot.Get();
  post.best = FirstLargest(known, n, &block_max);
  post.top = known[post.best];
  post.block_max = &block_max;
  if (!with_sum) return post;
  // The few places near the best first, without a branch per place, then their terms in order.
  static const QueryScratch<std::vector<uint32_t>> near_slot;
  std::vector<uint32_t>& near = near_slot.Get();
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

// The mass of each floor (PlaceDatabase::floors) over the places that carry weight. Floors are
// summed into buildings in the order their first weight came in, so that the sums do not depend
// on how the database numbers its floors.
class FloorMass {
 public:
  // The scratch masses are zero between answers but for the floors the answer before reached:
  // those are cleared, not every floor of the site.
  explicit FloorMass(const PlaceDatabase& places)
      : floors_(places.floors()), mass_(Masses()), order_(Order()), seen_(Seen()) {
    for (uint32_t f : order_) mass_[f] = 0.0, seen_[f] = 0;
    order_.clear();
    GrowTo(&mass_, floors_.size());
    GrowTo(&seen_, floors_.size());
  }
  void Add(uint32_t floor, double w) {
    if (!seen_[floor]) seen_[floor] = 1, order_.push_back(floor);
    mass_[floor] += w;
    total_ += w;
  }
  double total() const { return total_; }

  // The building with the most mass; ties go to the smaller id, so the answer does not depend on
  // the order places were met in.
  int32_t HeaviestBuilding() const {
    std::vector<std::pair<int32_t, double>> building_mass;
    for (uint32_t f : order_) {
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

  // The floor with the most mass within `building` (ties to the smaller id; floor 0 when none has
  // any), that mass, and the floor's index in PlaceDatabase::floors (floors().size() if not there).
  int32_t HeaviestFloor(int32_t building, double* weight, uint32_t* index) const {
    int32_t floor = 0;
    *weight = -1.0;
    *index = static_cast<uint32_t>(floors_.size());
    for (uint32_t f : order_) {
      if (floors_[f].first != building) continue;
      if (mass_[f] > *weight || (mass_[f] == *weight && floors_[f].second < floor)) {
        floor = floors_[f].second, *weight = mass_[f], *index = f;
      }
    }
    if (*index == floors_.size()) {
      *index = static_cast<uint32_t>(std::find(floors_.begin(), floors_.end(), std::make_pair(building, floor)) -
                                     floors_.begin());
    }
    return floor;
  }

  // The heaviest floor of `building` other than the floor at `answered` (its index), and its mass
  // (0 and floor 0 when the building has no other floor with mass; ties to the smaller id).
  int32_t RunnerUpFloor(int32_t building, uint32_t answered, double* weight) const {
    int32_t floor = 0;
    *weight = 0.0;
    for (uint32_t f : order_) {
      if (floors_[f].first != building || f == answered || !(mass_[f] > 0.0)) continue;
      if (mass_[f] > *weight || (mass_[f] == *weight && floors_[f].second < floor)) floor = floors_[f].second, *weight = mass_[f];
    }
    return floor;
  }

 private:
  // Query scratch (core/query_scratch.h), reused across answers; one FloorMass lives at a time per
  // call. Held by reference: each Get() is a call.
  static std::vector<double>& Masses() {
    static const QueryScratch<std::vector<double>> mass;
    return mass.Get();
  }
  static std::vector<uint32_t>& Order() {
    static const QueryScratch<std::vector<uint32_t>> order;
    return order.Get();
  }
  static std::vector<uint8_t>& Seen() {
    static const QueryScratch<std::vector<uint8_t>> seen;
    return seen.Get();
  }
  const std::vector<std::pair<int32_t, int32_t>>& floors_;
  std::vector<double>& mass_;
  std::vector<uint32_t>& order_;  // the floors with mass, in the order their first weight came in
  std::vector<uint8_t>& seen_;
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
  // The k most likely places, most likely first (ties: the lower index), in one pass that keeps
  // only k of them: no array of every place, no sort of it, for each request that asks for matches.
  static const QueryScratch<std::vector<uint32_t>> order_slot;
  std::vector<uint32_t>& order = order_slot.Get();
  order.clear();
  auto more_likely = [&](uint32_t a, uint32_t b) { return known[a] > known[b] || (known[a] == known[b] && a < b); };
  for (uint32_t p = 0; p < n; ++p) {
    if (order.size() == k && !more_likely(p, order.back())) continue;
    order.insert(std::upper_bound(order.begin(), order.end(), p, more_likely), p);
    if (order.size() > k) order.pop_back();
  }
  for (uint32_t r = 0; r < k; ++r) {
    const uint32_t p = order[r];
    const double prob = known[p] > post.top - kCutoffNats ? std::exp(known[p] - post.top) / post.sum : 0.0;
    result->matches.push_back(PlaceMatch{p, prob, known[p], places.location(p)});
  }
}

// The fingerprint evidence the posterior answer weighs places with: `count` places in increasing
// order with their distances. `complete` when it lists every place; otherwise every place it does
// not list is at distance exactly 1 (it shares no access point with the query).
struct Evidence {
  const uint32_t* place = nullptr;
  const double* distance = nullptr;
  const double* ll = nullptr;  // the log-likelihood of place[i]
  size_t count = 0;
  bool complete = false;
};

// Every place with its distance and log-likelihood (`ll`, one per place): `distances` when it has
// one per place, else the listed ones and the others at 1.
Evidence CompleteEvidence(uint32_t n, const Evidence& listed, const std::vector<double>* distances,
                          const double* ll) {
  static const QueryScratch<std::vector<uint32_t>> identity_slot;
  std::vector<uint32_t>& identity = identity_slot.Get();
  static const QueryScratch<std::vector<double>> dense_slot;
  std::vector<double>& dense = dense_slot.Get();
  if (identity.size() < n) {
    const size_t from = identity.size();
    identity.resize(n);
    std::iota(identity.begin() + static_cast<std::ptrdiff_t>(from), identity.end(), static_cast<uint32_t>(from));
  }
  const double* distance = distances ? distances->data() : nullptr;
  if (!distance) {
    dense.assign(n, 1.0);
    for (size_t i = 0; i < listed.count; ++i) dense[listed.place[i]] = listed.distance[i];
    distance = dense.data();
  }
  return Evidence{identity.data(), distance, ll, n, true};
}

// The area a step of the answer weighs places in: a building, or one floor (its index in
// PlaceDatabase::floors). Its visitor filters by it; the sparse enumeration reaches only its places.
struct UnlistedScope {
  bool whole_building = false;
  int32_t building = 0;
  uint32_t floor_index = 0;
};

// The places the fingerprint evidence does not list, over a dense array of every place's
// log-likelihood (one answer tail for both engines: this is what MakeAnswer and MakeFastAnswer give
// it; SparseUnlisted below is the sparse engine's).
class DenseUnlisted {
 public:
  DenseUnlisted(const double* ll, uint32_t n, const KnownPosterior& post) : ll_(ll), n_(n), post_(post) {}

  // Calls visit(p, log-likelihood) for every place not in `evidence` whose log-likelihood is at
  // least `threshold`, in increasing order; the blocks whose largest log-likelihood stays below it
  // are skipped whole.
  template <typename Visit>
  void ForEach(const Evidence& evidence, double threshold, const UnlistedScope&, Visit visit) const {
    const std::vector<double>& block_max = *post_.block_max;
    size_t i = 0;
    for (uint32_t b = 0; b < block_max.size(); ++b) {
      if (!(block_max[b] >= threshold)) continue;
      const uint32_t end = std::min(n_, (b + 1) * kBlock);
      for (uint32_t p = b * kBlock; p < end; ++p) {
        if (!(ll_[p] >= threshold)) continue;
        while (i < evidence.count && evidence.place[i] < p) ++i;
        if (i < evidence.count && evidence.place[i] == p) continue;
        visit(p, ll_[p]);
      }
    }
  }
  // Every place, the unlisted ones at distance 1.
  Evidence Complete(const Evidence& listed) const { return CompleteEvidence(n_, listed, nullptr, ll_); }

 private:
  const double* ll_;
  uint32_t n_;
  const KnownPosterior& post_;
};

// The places the sparse engine's evidence does not list: the other touched places and the
// untouched ones (sparse_likelihoods.h). A step reaches them through its area's places, and only
// when the heaviest of them all reaches its threshold.
class SparseUnlisted {
 public:
  // `heaviest_untouched`: the largest log-likelihood of an untouched place (or a bound on it).
  SparseUnlisted(const SparseLikelihoods& ll, double heaviest_untouched)
      : ll_(ll), heaviest_untouched_(heaviest_untouched) {}

  // As DenseUnlisted::ForEach, where `evidence` lists the engine's matched places (the listed
  // places are those with an overlap, SparseLikelihoods::matched), but in no particular order: the
  // other touched places from the engine's list (of the whole site: a visitor keeps its area's,
  // as it must for DenseUnlisted), then the untouched places of the area that pass, found without a
  // branch per place. The answer's steps do not depend on the order their places come in.
  template <typename Visit>
  void ForEach(const Evidence&, double threshold, const UnlistedScope& scope, Visit visit) const {
    if (!AnyReaches(threshold)) return;
    for (size_t i = 0; i < ll_.others.size(); ++i) {
      if (ll_.others_ll[i] >= threshold) visit(ll_.others[i], ll_.others_ll[i]);
    }
    if (!(heaviest_untouched_ >= threshold)) return;
    const auto [first, last] = scope.whole_building ? ll_.areas->OfBuilding(scope.building)
                                                    : ll_.areas->OfFloor(scope.floor_index);
    static const QueryScratch<std::vector<uint32_t>> passing_place_slot;
    std::vector<uint32_t>& passing_place = passing_place_slot.Get();
    static const QueryScratch<std::vector<double>> passing_ll_slot;
    std::vector<double>& passing_ll = passing_ll_slot.Get();
    const size_t n = static_cast<size_t>(last - first);
    GrowTo(&passing_place, n);
    GrowTo(&passing_ll, n);
    uint32_t* place = passing_place.data();
    double* ll = passing_ll.data();
    // Locals: through `ll_`, each store below could have changed its members.
    const double* base = ll_.base;
    const double constant = ll_.constant;
    const uint32_t* stamp = ll_.stamp;
    const uint32_t generation = ll_.generation;
    size_t count = 0;
    for (size_t i = 0; i < n; ++i) {
      const uint32_t p = first[i];
      const double lp = base[p] + constant;
      place[count] = p;
      ll[count] = lp;
      count += static_cast<size_t>((lp >= threshold) & (stamp[p] != generation));
    }
    for (size_t i = 0; i < count; ++i) visit(place[i], ll[i]);
  }
  // Every place, the unlisted ones at distance 1: a pass over every place, for the rare answers
  // whose bounds cannot exclude the unlisted ones (a non-finite best likelihood or temperature).
  Evidence Complete(const Evidence& listed) const {
    static const QueryScratch<std::vector<double>> every_slot;
    std::vector<double>& every = every_slot.Get();
    every.resize(ll_.num_places);
    for (uint32_t p = 0; p < ll_.num_places; ++p) every[p] = ll_.ll(p);
    return CompleteEvidence(ll_.num_places, listed, nullptr, every.data());
  }

 private:
  // Whether any place outside the matched ones has a log-likelihood of at least `threshold`.
  bool AnyReaches(double threshold) const {
    if (heaviest_untouched_ >= threshold) return true;
    for (double x : ll_.others_ll) {
      if (x >= threshold) return true;
    }
    return false;
  }

  const SparseLikelihoods& ll_;
  double heaviest_untouched_;
};

// The log-likelihood above which an unlisted place (distance 1) may reach log-weight `floor` at
// temperature `t`: t * (ll - top) - lambda >= floor. Lowered by a margin far above the rounding of
// that expression, so the places it admits include every one that reaches `floor`.
double UnlistedThreshold(double top, double floor, double lambda, double t) {
  const double margin = 1e-6 + 1e-9 * (std::abs(floor) + lambda);
  return top + (floor + lambda - margin) / t;
}

// The posterior answer's log-weights t * (ll - top) - lambda * distance of the listed places into
// `out` (-inf outside the building, whose floors `in_building` marks; null when every floor is the
// building's) and their floor indices into `floor_out`, and the largest of the log-weights (-inf
// when none is listed).
double ListedLogWeights(double top, double t, const Evidence& evidence, double lambda,
                        const uint32_t* floor_of_place, const uint8_t* in_building, double* out,
                        uint32_t* floor_out) {
  constexpr double kNone = -std::numeric_limits<double>::infinity();
  if (evidence.count == 0) return kNone;
  const uint32_t* place = evidence.place;
  const double* ll = evidence.ll;
  const double* distance = evidence.distance;
  size_t i = 0;
#if defined(__SSE2__)
  // Two at a time, each lane the scalar expression's operations (so its bits).
  const __m128d top2 = _mm_set1_pd(top), t2 = _mm_set1_pd(t), lambda2 = _mm_set1_pd(lambda);
  const __m128d none2 = _mm_set1_pd(kNone);
  for (; i + 2 <= evidence.count; i += 2) {
    const uint32_t f0 = floor_of_place[place[i]], f1 = floor_of_place[place[i + 1]];
    floor_out[i] = f0;
    floor_out[i + 1] = f1;
    const __m128d lw = _mm_sub_pd(_mm_mul_pd(t2, _mm_sub_pd(_mm_loadu_pd(ll + i), top2)),
                                  _mm_mul_pd(lambda2, _mm_loadu_pd(distance + i)));
    if (in_building) {
      const __m128d in = _mm_castsi128_pd(_mm_set_epi64x(-int64_t{in_building[f1] != 0}, -int64_t{in_building[f0] != 0}));
      _mm_storeu_pd(out + i, _mm_or_pd(_mm_and_pd(in, lw), _mm_andnot_pd(in, none2)));
    } else {
      _mm_storeu_pd(out + i, lw);
    }
  }
#endif
  for (; i < evidence.count; ++i) {
    const uint32_t f = floor_of_place[place[i]];
    const double lw = t * (ll[i] - top) - lambda * distance[i];
    out[i] = !in_building || in_building[f] ? lw : kNone;
    floor_out[i] = f;
  }
  return Largest(out, evidence.count);
}

// The floor masses of the posterior answer, summed exactly: each weight (in (0, 1], the heaviest
// place's being 1) is rounded once to a multiple of 2^-scale_bits and the multiples are added as
// integers, so the masses do not depend on the order the places come in (the listed places, then
// the unlisted ones) and both engines, which reach the places differently, get the same bits.
// scale_bits leaves room for `terms` weights of 1 in 63 bits, and is at most 52, where a
// weight's truncation is below a unit in the last place of the heaviest one.
// Its scratch sums are zero between answers: Add puts weights only on the floors Finish reads
// and clears (a weight of 0 on any other), so no answer passes over every floor of the site.
class ExactFloorMass {
 public:
  ExactFloorMass(size_t floors, size_t terms) : fixed_(Fixed()), floors_(floors) {
    GrowTo(&fixed_, kCopies * floors);
    int bits = 0;
    while (bits < 62 && (size_t{1} << bits) <= terms) ++bits;
    scale_bits_ = std::min(52, 62 - bits);
  }
  // Adds the weights weight[i] (each in [0, 1]; a 0 adds nothing) to the floors `floor[i]`, i in
  // [0, n): nonzero weights only to the floors Finish is given.
  void Add(const double* weight, const uint32_t* floor, size_t n) {
    const double scale = std::ldexp(1.0, scale_bits_);
    // Consecutive weights go to different copies of the sums, so that adds to one floor do not
    // wait for each other (integer sums: the copies add up to the same total in any order).
    int64_t* fixed = fixed_.data();
    const size_t stride = floors_;
    size_t i = 0;
    for (; i + kCopies <= n; i += kCopies) {
      for (size_t c = 0; c < kCopies; ++c) fixed[c * stride + floor[i + c]] += static_cast<int64_t>(weight[i + c] * scale);
    }
    for (; i < n; ++i) fixed[floor[i]] += static_cast<int64_t>(weight[i] * scale);
  }
  // The floors [first, last) (increasing indices) into `mass`, floor by floor, and their exact
  // total; clears their sums.
  double Finish(const uint32_t* first, const uint32_t* last, FloorMass* mass) {
    const double unit = std::ldexp(1.0, -scale_bits_);
    int64_t total = 0;
    for (const uint32_t* at = first; at != last; ++at) {
      const uint32_t f = *at;
      int64_t sum = 0;
      for (size_t c = 0; c < kCopies; ++c) sum += fixed_[c * floors_ + f], fixed_[c * floors_ + f] = 0;
      if (sum == 0) continue;
      mass->Add(static_cast<uint32_t>(f), static_cast<double>(sum) * unit);
      total += sum;
    }
    return static_cast<double>(total) * unit;
  }

 private:
  static std::vector<int64_t>& Fixed() {
    static const QueryScratch<std::vector<int64_t>> fixed_slot;
    std::vector<int64_t>& fixed = fixed_slot.Get();
    return fixed;
  }
  static constexpr size_t kCopies = 4;
  std::vector<int64_t>& fixed_;  // kCopies copies of the floors' sums
  size_t floors_;
  int scale_bits_ = 52;
};

// A distance that at least kBuildingVoters of distance[0, count) do not exceed (infinity when that
// bound would not help): the kBuildingVoters-th smallest of the minima of as many runs. Places come
// grouped by floor, so the running nearest ones change often; places beyond the bound cannot be
// among the nearest and skip that bookkeeping.
double VoterBound(const double* distance, size_t count) {
  constexpr size_t kRuns = 64;
  constexpr double kNone = std::numeric_limits<double>::infinity();
  if (count < 4 * kRuns) return kNone;
  double run_min[kRuns];
  for (size_t r = 0; r < kRuns; ++r) {
    const size_t begin = count * r / kRuns, end = count * (r + 1) / kRuns;
    run_min[r] = Smallest(distance + begin + 1, end - begin - 1, distance[begin]);
  }
  std::nth_element(run_min, run_min + (kBuildingVoters - 1), run_min + kRuns);
  const double bound = run_min[kBuildingVoters - 1];
  return bound >= 0.0 ? bound : kNone;  // a NaN bound would skip every place
}

// The building of the kBuildingVoters places nearest in fingerprint distance (into `voters`, as
// (-distance, place), nearest first): the listed places, then (when the evidence is not complete)
// unlisted ones at distance 1 in increasing order while they can still enter.
// The first voter is then the nearest place of all (NearestDistance).
int32_t VoteBuilding(const PlaceDatabase& places, const Evidence& evidence, double* share,
                     std::vector<std::pair<double, uint32_t>>* nearest_voters) {
  std::vector<std::pair<double, uint32_t>>& voters = *nearest_voters;
  voters.clear();
  // The farthest voter's distance once there are kBuildingVoters: only a nearer place can enter
  // (places come in increasing order, so a tie loses).
  double last = std::numeric_limits<double>::infinity();
  const double* distance = evidence.distance;
  const double bound = VoterBound(distance, evidence.count);
  auto consider = [&](size_t i) {
    if (!(distance[i] <= bound && distance[i] < last)) return;
    KeepLargest(&voters, kBuildingVoters, -distance[i], evidence.place[i]);
    if (voters.size() == kBuildingVoters) last = -voters.back().first;
  };
  size_t i = 0;
#if defined(__SSE2__)
  // Four at a time past the places that cannot enter (most of them), then those four one by one.
  const __m128d bound2 = _mm_set1_pd(bound);
  for (; i + 4 <= evidence.count; i += 4) {
    const __m128d last2 = _mm_set1_pd(last);
    const __m128d d0 = _mm_loadu_pd(distance + i), d1 = _mm_loadu_pd(distance + i + 2);
    const __m128d in0 = _mm_and_pd(_mm_cmple_pd(d0, bound2), _mm_cmplt_pd(d0, last2));
    const __m128d in1 = _mm_and_pd(_mm_cmple_pd(d1, bound2), _mm_cmplt_pd(d1, last2));
    if (_mm_movemask_pd(_mm_or_pd(in0, in1)) == 0) continue;
    for (size_t j = i; j < i + 4; ++j) consider(j);
  }
#endif
  for (; i < evidence.count; ++i) consider(i);
  if (!evidence.complete && (voters.size() < kBuildingVoters || voters.back().first <= -1.0)) {
    size_t listed = 0;
    for (uint32_t p = 0; p < places.num_places(); ++p) {
      if (listed < evidence.count && evidence.place[listed] == p) {
        ++listed;
        continue;
      }
      if (voters.size() == kBuildingVoters &&
          !(-1.0 > voters.back().first || (-1.0 == voters.back().first && p < voters.back().second))) {
        break;
      }
      KeepLargest(&voters, kBuildingVoters, -1.0, p);
    }
  }
  return TallyVote(places, voters, share);
}

// The fingerprint distance to the nearest place, from VoteBuilding's voters: the smallest distance of
// the evidence (NaNs passed over) and 1 (the unlisted places'), as a pass over the evidence would
// find it. The nearest listed place always enters the vote (it is within the voters' bound and
// nearer than the farthest voter, or ties every voter), and no voter is nearer than it; an unlisted
// place votes at 1. 1 when no place voted.
double NearestDistance(const std::vector<std::pair<double, uint32_t>>& voters) {
  if (voters.empty()) return 1.0;
  const double nearest = -voters.front().first;
  return nearest < 1.0 ? nearest : 1.0;
}

// The `keep` places of the largest position log-weights (ties to the smaller place), largest first.
class Nearest {
 public:
  explicit Nearest(size_t keep) : kept_(Kept()), keep_(keep) { kept_.clear(); }
  // The places kept do not depend on the order they come in: a tie with the last kept one goes to
  // the smaller place (KeepLargest).
  // Most candidates lose to the last kept one: that test reads only members the caller's loop can
  // keep in registers.
  void Consider(double lw, uint32_t p) {
    if (full_ && !(lw >= last_)) return;
    KeepLargest(&kept_, keep_, lw, p);
    full_ = kept_.size() == keep_;
    if (full_) last_ = kept_.back().first;
  }
  bool full() const { return full_; }
  double last() const { return last_; }  // once full()
  const std::vector<std::pair<double, uint32_t>>& kept() const { return kept_; }

 private:
  static std::vector<std::pair<double, uint32_t>>& Kept() {
    static const QueryScratch<std::vector<std::pair<double, uint32_t>>> kept_slot;  // (log-weight, place)
    std::vector<std::pair<double, uint32_t>>& kept = kept_slot.Get();
    return kept;
  }
  std::vector<std::pair<double, uint32_t>>& kept_;
  size_t keep_;
  bool full_ = false;
  double last_ = -std::numeric_limits<double>::infinity();
};

// nearest->Consider(tp * (ll - top) - lambda * distance, place) for the listed places
// evidence[index[c]], c in [0, count): four weights at a time, and past the four when none reaches
// the last kept weight (most of them, once `keep` are kept). Out of line, so that its loop keeps
// its values in registers.
[[gnu::noinline]] void ConsiderListed(const Evidence& evidence, const uint32_t* index, size_t count, double top,
                                      double tp, double lambda, Nearest* nearest) {
  const double* ll = evidence.ll;
  const double* distance = evidence.distance;
  const uint32_t* place = evidence.place;
  size_t c = 0;
  for (; c + 4 <= count; c += 4) {
    double lw[4];
    for (size_t j = 0; j < 4; ++j) lw[j] = tp * (ll[index[c + j]] - top) - lambda * distance[index[c + j]];
    if (nearest->full()) {
      const double last = nearest->last();
      if (!(lw[0] >= last) & !(lw[1] >= last) & !(lw[2] >= last) & !(lw[3] >= last)) continue;
    }
    for (size_t j = 0; j < 4; ++j) nearest->Consider(lw[j], place[index[c + j]]);
  }
  for (; c < count; ++c) nearest->Consider(tp * (ll[index[c]] - top) - lambda * distance[index[c]], place[index[c]]);
}

// Moves the answered position options.position_knn_blend of the way to the kNN position of
// `voters` ((-distance, place)): the mean of those on the answered floor, each weighing
// 1 / (distance + 1e-6) as in the vote. Unchanged when no voter is on that floor.
void BlendVotersPosition(const PlaceDatabase& places, const std::vector<std::pair<double, uint32_t>>& voters,
                         uint32_t floor_index, const AnswerOptions& options, LocalizeResult* result) {
  double wx = 0.0, wy = 0.0, wsum = 0.0;
  for (const auto& [negative_distance, p] : voters) {
    if (places.floor_of_place()[p] != floor_index) continue;
    const double w = 1.0 / (-negative_distance + 1e-6);
    wx += w * places.location(p).x;
    wy += w * places.location(p).y;
    wsum += w;
  }
  if (!(wsum > 0.0)) return;
  const double b = options.position_knn_blend;
  result->location.x = (1.0 - b) * result->location.x + b * (wx / wsum);
  result->location.y = (1.0 - b) * result->location.y + b * (wy / wsum);
}

// The posterior answer without fingerprint evidence: the tempered FAB-MAP posterior over every
// place decides the building and the floor, and weighs the position.
void FabMapPosterior(const PlaceDatabase& places, const std::vector<double>& ll, const KnownPosterior& post,
                     const AnswerOptions& options, LocalizeResult* result, double* spread_m) {
  const uint32_t n = places.num_places();
  const double* known = ll.data();
  const double top = post.top, t = options.temperature;
  const uint32_t* floor_of_place = places.floor_of_place();
  static const QueryScratch<std::vector<double>> log_weights_slot;
  std::vector<double>& log_weights = log_weights_slot.Get();
  log_weights.resize(n);
  double* log_weight = log_weights.data();
  for (uint32_t p = 0; p < n; ++p) log_weight[p] = t * (known[p] - top);
  const double heaviest = *std::max_element(log_weight, log_weight + n);
  FloorMass mass(places);
  const double cutoff = heaviest - kTemperedCutoff;
  for (uint32_t p = 0; p < n; ++p) {
    if (log_weight[p] > cutoff) mass.Add(floor_of_place[p], std::exp(log_weight[p] - heaviest));
  }
  const int32_t building = mass.HeaviestBuilding();
  double floor_weight = 0.0;
  uint32_t floor_index = 0;
  const int32_t floor = mass.HeaviestFloor(building, &floor_weight, &floor_index);
  result->confidence = floor_weight / mass.total();
  Nearest nearest(static_cast<size_t>(std::max(1, options.position_places)));
  const double tp = options.position_temperature;
  for (uint32_t p = 0; p < n; ++p) {
    if (floor_of_place[p] == floor_index) nearest.Consider(tp * (known[p] - top), p);
  }
  SetPosition(nearest.kept(), places.locations().data(), building, floor, options, result, spread_m);
}

// Whether the new-place probability is the fitted one on the fingerprint distance (answer.h), which
// then takes the place of FAB-MAP's own.
bool FittedNewPlace(const AnswerOptions& options) {
  return options.new_place_slope > 0.0 && options.new_place_prior > 0.0;
}

// The fitted new-place probability from the nearest place's fingerprint distance (answer.h).
double FingerprintNewPlace(double nearest, const AnswerOptions& options) {
  const double prior = options.new_place_prior;
  const double logit =
      options.new_place_offset + options.new_place_slope * nearest + std::log(prior) - std::log1p(-prior);
  return 1.0 / (1.0 + std::exp(-logit));
}

// The posterior answer with fingerprint evidence (answer.h). Each step runs over the listed places;
// when the evidence is not complete, the unlisted places (distance 1, so log-weight at most -lambda)
// join a step only when the listed ones do not prove them too light for it, and then only those
// whose log-likelihood can reach it. Each step's result does not depend on the order its places
// come in (the floor masses are exact sums, ExactFloorMass; the position's places are the largest
// under a total order), so the listed places and the unlisted ones that join give the answer of
// every place, bit for bit.
// `unlisted` enumerates the places the evidence does not list (DenseUnlisted, SparseUnlisted); `top`
// is the largest log-likelihood of any place.
template <typename Unlisted>
void FingerprintPosterior(const PlaceDatabase& places, double top, const Unlisted& unlisted, Evidence evidence,
                          const AnswerOptions& options, LocalizeResult* result, double* spread_m) {
  const double t = options.temperature, tp = options.position_temperature, lambda = options.fingerprint_weight;
  const uint32_t* floor_of_place = places.floor_of_place();
  const std::vector<std::pair<int32_t, int32_t>>& floors = places.floors();
  // The bounds on unlisted places need positive temperatures and a finite best place.
  if (!evidence.complete && !(t > 0.0 && tp > 0.0 && std::isfinite(top))) evidence = unlisted.Complete(evidence);

  // The building is the kNN baseline's vote among the places nearest in fingerprint distance: a low
  // temperature spreads the weight over many places, and a big building's many weak matches must
  // not outvote a small building's few strong ones.
  double building_share = 1.0;
  static const QueryScratch<std::vector<std::pair<double, uint32_t>>> voters_slot;
  std::vector<std::pair<double, uint32_t>>& voters = voters_slot.Get();
  const int32_t building = VoteBuilding(places, evidence, &building_share, &voters);
  // The nearest place's distance keys the fitted new-place probability and the accuracy radius.
  const double nearest_distance = NearestDistance(voters);
  if (FittedNewPlace(options)) result->new_place_probability = FingerprintNewPlace(nearest_distance, options);
  // Per floor index, 1 on the building's floors: zero between answers, set and cleared here on the
  // building's floors alone.
  static const QueryScratch<std::vector<uint8_t>> in_building_slot;
  std::vector<uint8_t>& in_building = in_building_slot.Get();
  GrowTo(&in_building, floors.size());
  const auto [building_floors, building_floors_end] = places.FloorsOf(building);
  for (const uint32_t* f = building_floors; f != building_floors_end; ++f) in_building[*f] = 1;
  struct ClearOnExit {
    const uint32_t* first;
    const uint32_t* last;
    uint8_t* marks;
    ~ClearOnExit() {
      for (const uint32_t* f = first; f != last; ++f) marks[*f] = 0;
    }
  } clear_in_building{building_floors, building_floors_end, in_building.data()};
  // The building has every floor (a site of one building).
  const bool every_floor = static_cast<size_t>(building_floors_end - building_floors) == floors.size();
  const uint8_t* listed_in_building = every_floor ? nullptr : in_building.data();

  static const QueryScratch<std::vector<double>> log_weights_slot;
  std::vector<double>& log_weights = log_weights_slot.Get();
  static const QueryScratch<std::vector<uint32_t>> listed_floors_slot;
  std::vector<uint32_t>& listed_floors = listed_floors_slot.Get();
  GrowTo(&log_weights, evidence.count);
  GrowTo(&listed_floors, evidence.count);
  double heaviest = ListedLogWeights(top, t, evidence, lambda, floor_of_place, listed_in_building, log_weights.data(),
                                     listed_floors.data());
  // The unlisted places of the building that may carry weight (log-likelihood at least
  // `gathered_from`), beside the listed ones: the mass below is exact, so it does not need them in
  // place order among the others.
  // Scratch arrays sized to every place once (a visit writes its slot, without push_back's
  // bookkeeping per array), `gathered` of them filled.
  struct Gathered {
    std::vector<uint32_t> place, floor;
    std::vector<double> ll, weight;
  };
  static const QueryScratch<Gathered> gathered_slot;
  Gathered& gathered_scratch = gathered_slot.Get();
  std::vector<uint32_t>& gathered_place = gathered_scratch.place;
  std::vector<uint32_t>& gathered_floor = gathered_scratch.floor;
  std::vector<double>& gathered_ll = gathered_scratch.ll;
  std::vector<double>& gathered_weight = gathered_scratch.weight;
  if (gathered_place.size() < places.num_places()) {
    gathered_place.resize(places.num_places());
    gathered_floor.resize(places.num_places());
    gathered_ll.resize(places.num_places());
    gathered_weight.resize(places.num_places());
  }
  size_t gathered = 0;
  double gathered_from = std::numeric_limits<double>::infinity();
  if (!evidence.complete && !(-lambda <= heaviest - kTemperedCutoff)) {
    const double threshold = UnlistedThreshold(top, heaviest - kTemperedCutoff, lambda, t);
    if (std::isnan(threshold)) {
      evidence = unlisted.Complete(evidence);
      GrowTo(&log_weights, evidence.count);
      GrowTo(&listed_floors, evidence.count);
      heaviest = ListedLogWeights(top, t, evidence, lambda, floor_of_place, listed_in_building, log_weights.data(),
                                  listed_floors.data());
    } else {
      gathered_from = threshold;
      uint32_t* place_out = gathered_place.data();
      uint32_t* floor_out = gathered_floor.data();
      double* ll_out = gathered_ll.data();
      double* weight_out = gathered_weight.data();
      unlisted.ForEach(evidence, threshold, UnlistedScope{true, building, 0}, [&](uint32_t p, double lp) {
        const uint32_t f = floor_of_place[p];
        if (!in_building[f]) return;
        place_out[gathered] = p;
        floor_out[gathered] = f;
        ll_out[gathered] = lp;
        weight_out[gathered] = t * (lp - top) - lambda * 1.0;
        ++gathered;
      });
      // No gathered weight is NaN (its log-likelihood reached the threshold and does not exceed
      // the finite top) or zero (it is at most -lambda), so their largest is a running maximum's
      // in any order.
      if (gathered > 0) {
        const double gathered_heaviest = Largest(weight_out, gathered);
        heaviest = gathered_heaviest > heaviest ? gathered_heaviest : heaviest;
      }
    }
  }

  // The mass of each floor of the building over the places that carry weight (above the cutoff):
  // their weights relative to the heaviest, 0 for the others, then the sums, whose precision
  // depends on how many carry weight.
  const double cutoff = heaviest - kTemperedCutoff;
  static const QueryScratch<std::vector<double>> listed_mass_slot, gathered_mass_slot;
  std::vector<double>& listed_mass = listed_mass_slot.Get();
  std::vector<double>& gathered_mass = gathered_mass_slot.Get();
  GrowTo(&listed_mass, evidence.count);
  GrowTo(&gathered_mass, gathered);
  const size_t count = BoundedExpAbove(log_weights.data(), evidence.count, heaviest, cutoff, listed_mass.data()) +
                       BoundedExpAbove(gathered_weight.data(), gathered, heaviest, cutoff,
                                       gathered_mass.data());
  ExactFloorMass exact(floors.size(), count);
  exact.Add(listed_mass.data(), listed_floors.data(), evidence.count);
  exact.Add(gathered_mass.data(), gathered_floor.data(), gathered);
  FloorMass mass(places);
  const double total = exact.Finish(building_floors, building_floors_end, &mass);
  double floor_weight = 0.0;
  uint32_t floor_index = 0;
  const int32_t floor = mass.HeaviestFloor(building, &floor_weight, &floor_index);
  result->confidence = building_share * floor_weight / total;
  double runner_up_weight = 0.0;
  result->runner_up_floor = mass.RunnerUpFloor(building, floor_index, &runner_up_weight);
  result->floor_share = total > 0.0 ? floor_weight / total : 0.0;
  result->runner_up_share = total > 0.0 ? runner_up_weight / total : 0.0;

  // The position: the mean of that floor's position_places heaviest places, weighted with the
  // position temperature (sharper than the decision's: the floor is a vote over many places, the
  // position should follow the few best). Which places are kept does not depend on the order they
  // are considered in.
  Nearest nearest(static_cast<size_t>(std::max(1, options.position_places)));
  // The listed places of the floor first, without a branch per place (a building's floors
  // interleave in place order).
  static const QueryScratch<std::vector<uint32_t>> on_floor_slot;
  std::vector<uint32_t>& on_floor = on_floor_slot.Get();
  GrowTo(&on_floor, evidence.count);
  size_t on_floor_count = 0;
  size_t listed = 0;
#if defined(__SSE2__)
  // Four floors at a time past the places of other floors (which come in runs).
  const __m128i answered_floor = _mm_set1_epi32(static_cast<int32_t>(floor_index));
  for (; listed + 4 <= evidence.count; listed += 4) {
    const __m128i four = _mm_loadu_si128(reinterpret_cast<const __m128i*>(listed_floors.data() + listed));
    if (_mm_movemask_epi8(_mm_cmpeq_epi32(four, answered_floor)) == 0) continue;
    for (size_t i = listed; i < listed + 4; ++i) {
      on_floor[on_floor_count] = static_cast<uint32_t>(i);
      on_floor_count += listed_floors[i] == floor_index ? 1 : 0;
    }
  }
#endif
  for (size_t i = listed; i < evidence.count; ++i) {
    on_floor[on_floor_count] = static_cast<uint32_t>(i);
    on_floor_count += listed_floors[i] == floor_index ? 1 : 0;
  }
  ConsiderListed(evidence, on_floor.data(), on_floor_count, top, tp, lambda, &nearest);
  for (size_t g = 0; g < gathered; ++g) {
    if (gathered_floor[g] == floor_index) nearest.Consider(tp * (gathered_ll[g] - top) - lambda * 1.0, gathered_place[g]);
  }
  if (!evidence.complete && (!nearest.full() || !(nearest.last() > -lambda))) {
    // Unlisted places of the floor may enter: those that can reach the last kept weight (ties go to
    // the smaller place, so reaching it is enough), or all of them while fewer than `keep` are kept.
    const double threshold = nearest.full() ? UnlistedThreshold(top, nearest.last(), lambda, tp)
                                            : -std::numeric_limits<double>::infinity();
    unlisted.ForEach(evidence, threshold, UnlistedScope{false, 0, floor_index}, [&](uint32_t p, double lp) {
      // The gathered places of this floor were considered above.
      if (floor_of_place[p] == floor_index && !(lp >= gathered_from)) nearest.Consider(tp * (lp - top) - lambda * 1.0, p);
    });
  }
  SetPosition(nearest.kept(), places.locations().data(), building, floor, options, result, spread_m);
  if (options.position_knn_blend > 0.0) BlendVotersPosition(places, voters, floor_index, options, result);
  // The radius by how well the survey explains the scan (answer.h).
  if (options.nearest_accuracy.calibrated()) result->accuracy_m = options.nearest_accuracy.Radius(nearest_distance);
}

// Every answer from its evidence: null for FAB-MAP alone.
LocalizeResult Answer(const PlaceDatabase& places, const std::vector<double>& ll, const Evidence* evidence,
                      AnswerMode mode, const AnswerOptions& options, int top_k, double* spread_m) {
  LocalizeResult result;
  if (places.num_places() == 0) return result;
  const bool fitted_new_place = evidence && FittedNewPlace(options);
  const bool with_sum = mode == AnswerMode::kTop1 || top_k > 0 || !fitted_new_place;
  // With fitted_new_place, FingerprintPosterior sets the new-place probability.
  const KnownPosterior post = PosteriorOverKnown(places, ll, options, with_sum, &result);
  if (mode == AnswerMode::kTop1) {
    result.location = places.location(post.best);
    result.confidence = 1.0 / post.sum;
    result.accuracy_m = options.top1_accuracy.Radius(0.0);
    if (spread_m) *spread_m = 0.0;
  } else if (evidence) {
    FingerprintPosterior(places, post.top, DenseUnlisted(ll.data(), places.num_places(), post), *evidence, options,
                         &result, spread_m);
  } else {
    FabMapPosterior(places, ll, post, options, &result, spread_m);
  }
  AddTopMatches(places, ll, post, top_k, &result);
  return result;
}

}  // namespace

LocalizeResult MakeAnswer(const PlaceDatabase& places, const std::vector<double>& ll,
                          const std::vector<double>& distances, AnswerMode mode, const AnswerOptions& options,
                          int top_k, double* spread_m) {
  const uint32_t n = places.num_places();
  if (mode == AnswerMode::kPosterior && distances.size() == n && n > 0 && options.fingerprint_weight > 0.0) {
    const Evidence every = CompleteEvidence(n, Evidence{}, &distances, ll.data());
    return Answer(places, ll, &every, mode, options, top_k, spread_m);
  }
  return Answer(places, ll, nullptr, mode, options, top_k, spread_m);
}

LocalizeResult MakeFastAnswer(const PlaceDatabase& places, const std::vector<double>& ll,
                              const FingerprintMatches* matches, AnswerMode mode, const AnswerOptions& options,
                              int top_k, double* spread_m) {
  if (mode == AnswerMode::kPosterior && matches != nullptr && options.fingerprint_weight > 0.0) {
    static const QueryScratch<std::vector<double>> visited_ll_slot;
    std::vector<double>& visited_ll = visited_ll_slot.Get();
    visited_ll.resize(matches->places.size());
    for (size_t i = 0; i < visited_ll.size(); ++i) visited_ll[i] = ll[matches->places[i]];
    const Evidence visited{matches->places.data(), matches->distances.data(), visited_ll.data(),
                           matches->places.size(), false};
    return Answer(places, ll, &visited, mode, options, top_k, spread_m);
  }
  return Answer(places, ll, nullptr, mode, options, top_k, spread_m);
}

bool SparseAnswerApplies(AnswerMode mode, const AnswerOptions& options, int top_k) {
  return mode == AnswerMode::kPosterior && options.fingerprint_weight > 0.0 && FittedNewPlace(options) &&
         top_k <= 0;
}

LocalizeResult MakeSparseAnswer(const PlaceDatabase& places, const SparseLikelihoods& ll, const AnswerOptions& options,
                                double* spread_m) {
  LocalizeResult result;
  if (places.num_places() == 0) return result;
  // The largest log-likelihood: the touched places', or the heaviest untouched place's (the first
  // untouched one by base). The heaviest place of all bounds the untouched ones: when that bound
  // cannot beat the touched places, the walk to the first untouched place is not needed.
  double top = -std::numeric_limits<double>::infinity();
  if (!ll.matched_ll.empty()) top = std::max(top, Largest(ll.matched_ll.data(), ll.matched_ll.size()));
  if (!ll.others_ll.empty()) top = std::max(top, Largest(ll.others_ll.data(), ll.others_ll.size()));
  double heaviest_untouched = ll.untouched_ll(ll.by_base[0]);
  if (heaviest_untouched > top || !std::isfinite(top)) {
    heaviest_untouched = -std::numeric_limits<double>::infinity();
    for (uint32_t r = 0; r < ll.num_places; ++r) {
      if (ll.touched(ll.by_base[r])) continue;
      heaviest_untouched = ll.untouched_ll(ll.by_base[r]);
      break;
    }
    top = heaviest_untouched > top ? heaviest_untouched : top;
  }
  const Evidence matched{ll.matched.places.data(), ll.matched.distances.data(), ll.matched_ll.data(),
                         ll.matched.places.size(), false};
  FingerprintPosterior(places, top, SparseUnlisted(ll, heaviest_untouched), matched, options, &result, spread_m);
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
  static const QueryScratch<std::vector<std::pair<double, uint32_t>>> kept_slot;  // (log-weight, place)
  std::vector<std::pair<double, uint32_t>>& kept = kept_slot.Get();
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
