// Cutting labelled scans into the walks they came from, for fitting the tracking filter and for
// evaluating it: scans grouped by phone, then user, in time order, with a new track wherever more
// than `max_gap_s` pass between two scans. Timestamps are in seconds, as in UJIIndoorLoc's layout.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/scan.h"

namespace fabloc {

inline constexpr int64_t kTrackGapSeconds = 120;

// Indices into `scans`, one vector per track, each in time order (ties keep the file's order).
std::vector<std::vector<size_t>> SplitIntoTracks(const std::vector<LabelledScan>& scans,
                                                 int64_t max_gap_s = kTrackGapSeconds);

}  // namespace fabloc
