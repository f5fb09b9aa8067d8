// The default answer's floor weighed against the raw-RSSI kNN baseline's floor vote.
//
// The posterior answer's floor is the heaviest of its building under the tempered FAB-MAP and
// fingerprint weights, whose fingerprint distances quantize each RSSI to its bin; the kNN baseline
// (knn.h) votes with the raw RSSI of its nearest training scans. On some users' scans the second
// decides the floor better (UJIIndoorLoc users split with seed 11: kNN's score 0.864 against the
// answer's 0.858), on others worse, so neither replaces the other: each floor f of the answered
// building scores
//   (1 - w) * answer_share(f) + w * knn_share(f),
// the answer's share of the building's weight (LocalizeResult::floor_share, runner_up_share) and
// kNN's share of its neighbours' vote (KnnAnswer::floor_votes), and the answer takes kNN's floor,
// with kNN's position, when that floor scores higher than its own. Only the answer's two heaviest
// floors have a share here: another floor of kNN's counts as share 0 for the answer. The weight w
// (AnswerOptions::knn_floor_weight) is fitted per site on held-out training users (tuning.h);
// 0 keeps the answer. The building is the answer's: kNN is heard only when it names the same one.
#pragma once

#include "core/knn.h"
#include "core/site_model.h"

namespace fabloc {

// Whether `result` takes `knn`'s floor and position at weight `weight` (above); true moves it, sets
// its confidence to the building's mass times the new floor's blended score, and marks it
// (LocalizeResult::floor_from_knn_vote).
bool VoteKnnFloor(const KnnAnswer& knn, double weight, LocalizeResult* result);

}  // namespace fabloc
