// The walking direction of each training scan, for the tracking filter's heading-dependent evidence.
//
// A fingerprint depends on which way the walker faced: the body shadows the access points behind
// it, and a scan's readings are gathered over the seconds before its timestamp. Training data that
// was walked (scans cut into tracks by phone, user and time, track_sequences.h) gives each scan the
// direction from the scan before it to the scan after it on its track, on the same building and
// floor; a track knows its own heading from its smoother, and the filter weighs the scan's places
// by how well their heading agrees (track_filter.h).
#pragma once

#include <cmath>
#include <vector>

#include "core/scan.h"

namespace fabloc {

// A scan with no heading: alone on its track, standing still, or beside a floor change.
inline bool HasHeading(float heading) { return std::isfinite(heading); }

// One heading per scan in radians (atan2 of the y and x displacement), NaN where there is none.
std::vector<float> ScanHeadings(const std::vector<LabelledScan>& scans);

}  // namespace fabloc
