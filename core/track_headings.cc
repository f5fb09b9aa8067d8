// Training scans' walking directions; see track_headings.h.
#include "core/track_headings.h"

#include <limits>

#include "core/track_sequences.h"

namespace fabloc {
namespace {

// Displacements shorter than this (metres) between the scans around one say nothing of direction.
constexpr double kMinDisplacementM = 0.3;

bool SameFloor(const LabelledScan& a, const LabelledScan& b) {
  return a.location.building == b.location.building && a.location.floor == b.location.floor;
}

}  // namespace

std::vector<float> ScanHeadings(const std::vector<LabelledScan>& scans) {
  std::vector<float> headings(scans.size(), std::numeric_limits<float>::quiet_NaN());
  for (const std::vector<size_t>& track : SplitIntoTracks(scans)) {
    for (size_t k = 0; k < track.size(); ++k) {
      const LabelledScan& at = scans[track[k]];
      const LabelledScan& before = k > 0 && SameFloor(scans[track[k - 1]], at) ? scans[track[k - 1]] : at;
      const LabelledScan& after = k + 1 < track.size() && SameFloor(scans[track[k + 1]], at) ? scans[track[k + 1]] : at;
      const double dx = after.location.x - before.location.x, dy = after.location.y - before.location.y;
      if (std::hypot(dx, dy) >= kMinDisplacementM) headings[track[k]] = static_cast<float>(std::atan2(dy, dx));
    }
  }
  return headings;
}

}  // namespace fabloc
