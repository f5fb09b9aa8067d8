// Turning place log-likelihoods into an answer; see answer.h.
#include "core/answer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <utility>

namespace fabloc {
namespace {

// Places more than this many nats below the best weigh less than e^-40 and are skipped.
constexpr double kCutoffNats = 40.0;
// Posterior-answer weights below e^-25 of the heaviest are skipped.
constexpr double kTemperedCutoff = 25.0;

double LogMeanExp(const double* begin, const double* end) {
  if (begin == end) return -std::numeric_limits<double>::infinity();
  double m = *std::max_element(begin, end);
  double sum = 0.0;
  for (const double* p = begin; p != end; ++p) sum += std::exp(*p - m);
  return m + std::log(sum / static_cast<double>(end - begin));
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
    const double lambda = distances.size() == n ? options.fingerprint_weight : 0.0;
    thread_local std::vector<double> log_weight;
    log_weight.resize(n);
    double heaviest = -std::numeric_limits<double>::infinity();
    for (uint32_t p = 0; p < n; ++p) {
      log_weight[p] = t * (known[p] - top) - (lambda > 0.0 ? lambda * distances[p] : 0.0);
      heaviest = std::max(heaviest, log_weight[p]);
    }
    const double cutoff = heaviest - kTemperedCutoff;
    std::map<int32_t, double> building_mass;
    std::map<std::pair<int32_t, int32_t>, double> floor_mass;
    double total = 0.0;
    for (uint32_t p = 0; p < n; ++p) {
      if (log_weight[p] <= cutoff) continue;
      const double w = std::exp(log_weight[p] - heaviest);
      const Location& loc = places.location(p);
      building_mass[loc.building] += w;
      floor_mass[{loc.building, loc.floor}] += w;
      total += w;
    }
    // Building first (the most robust decision), then the floor within it.
    const int32_t building =
        std::max_element(building_mass.begin(), building_mass.end(),
                         [](const auto& a, const auto& b) { return a.second < b.second; })->first;
    int32_t floor = 0;
    double floor_weight = -1.0;
    for (const auto& [key, mass] : floor_mass) {
      if (key.first == building && mass > floor_weight) floor = key.second, floor_weight = mass;
    }
    result.confidence = floor_weight / total;
    std::vector<uint32_t> on_floor;
    for (uint32_t p = 0; p < n; ++p) {
      const Location& loc = places.location(p);
      if (log_weight[p] > cutoff && loc.building == building && loc.floor == floor) on_floor.push_back(p);
    }
    const size_t keep = std::min<size_t>(on_floor.size(), std::max(1, options.position_places));
    std::partial_sort(on_floor.begin(), on_floor.begin() + keep, on_floor.end(),
                      [&](uint32_t a, uint32_t b) { return log_weight[a] > log_weight[b]; });
    double wx = 0.0, wy = 0.0, wsum = 0.0;
    for (size_t k = 0; k < keep; ++k) {
      const double w = std::exp(log_weight[on_floor[k]] - heaviest);
      wx += w * places.location(on_floor[k]).x;
      wy += w * places.location(on_floor[k]).y;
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
