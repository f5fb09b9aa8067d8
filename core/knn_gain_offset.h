// The raw-RSSI kNN answer of a scan from a phone whose gain differs from the survey phones'.
//
// Phones read the same signal several dB apart (their antennas and chipsets), which shifts every
// reading of a scan alike; the kNN baseline's powed RSSI and Sorensen distance (knn.h) are not
// invariant to that shift, and most scans a site answers come from phones that never surveyed it.
// The scan is answered at five shifts of all its readings, -range, -range/2, 0, range/2 and range
// dB, and the answer whose k nearest training scans lie nearest on average (KnnAnswer::
// mean_distance) is kept: the shift that best explains the scan by the survey. The range
// (AnswerOptions::knn_offset_range_db) is fitted per site on held-out training users, who are
// mostly other phones (tuning.h); 0 answers the readings as they are. The five shifts are
// searched at once (KnnLocalizer::LocalizeAtBestShift): the same answer as five Localize calls.
#pragma once

#include <vector>

#include "core/knn.h"
#include "core/scan.h"
#include "core/status.h"

namespace fabloc {

// `knn`'s answer to `readings` at the best of the shifts above (`range_db` >= 0; 0: no shift). The
// readings' errors are those of KnnLocalizer::Localize.
StatusOr<KnnAnswer> LocalizeAtBestOffset(const KnnLocalizer& knn, const std::vector<Reading>& readings,
                                         double range_db);

}  // namespace fabloc
