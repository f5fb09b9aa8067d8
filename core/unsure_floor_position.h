// The posterior position when the floor decision is unsure.
//
// A scan answered on the wrong floor is placed among that floor's places, which can be far from
// where the scan was taken (UJIIndoorLoc, held-out users of the seed-11 training side: wrong-floor
// answers erred 22 m on average). When the answered floor holds less than
// AnswerOptions::unsure_floor_share of its building's weight, the position moves
// `unsure_floor_knn_share` of the way to the kNN position of the building's voters on every floor
// (the nearest fingerprints, weighted 1 / distance): where floors are stacked, their positions
// follow the scan's spot whatever floor they were surveyed on. Where they are not, the site's
// held-out training users choose a threshold of 0 (tuning.h), which leaves every position as it was.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "core/answer.h"
#include "core/place_database.h"

namespace fabloc {

// `voters` as (-distance, place), `floor_share` the answered floor's fraction of the building's
// weight. Moves result->location's x and y; its building and floor stay. Unchanged when the
// decision is sure enough or no voter is in `building`.
void MoveUnsureFloorPosition(const PlaceDatabase& places, const std::vector<std::pair<double, uint32_t>>& voters,
                             int32_t building, double floor_share, const AnswerOptions& options,
                             LocalizeResult* result);

}  // namespace fabloc
