// The answer's floor against the raw-RSSI kNN floor vote; see knn_floor_vote.h.
#include "core/knn_floor_vote.h"

#include <algorithm>

namespace fabloc {
namespace {

double KnnShare(const KnnAnswer& knn, int32_t floor) {
  for (const auto& [f, share] : knn.floor_votes) {
    if (f == floor) return share;
  }
  return 0.0;
}

}  // namespace

bool VoteKnnFloor(const KnnAnswer& knn, double weight, LocalizeResult* result) {
  Location& answer = result->location;
  if (!(weight > 0.0) || knn.location.building != answer.building || knn.location.floor == answer.floor) return false;
  const int32_t other = knn.location.floor;
  const double answer_other = other == result->runner_up_floor ? result->runner_up_share : 0.0;
  const double own = (1.0 - weight) * result->floor_share + weight * KnnShare(knn, answer.floor);
  const double theirs = (1.0 - weight) * answer_other + weight * KnnShare(knn, other);
  if (!(theirs > own)) return false;
  answer = knn.location;
  // The confidence is the answered floor's mass: the building's mass times the winning floor's
  // blended share, no longer the share of the floor the answer left.
  const double building_mass = result->floor_share > 0.0 ? result->confidence / result->floor_share : 1.0;
  result->confidence = std::min(1.0, building_mass * theirs);
  result->floor_from_knn_vote = true;
  return true;
}

}  // namespace fabloc
