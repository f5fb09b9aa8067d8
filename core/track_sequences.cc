// Cutting scans into tracks; see track_sequences.h.
#include "core/track_sequences.h"

#include <algorithm>
#include <numeric>
#include <tuple>

namespace fabloc {

std::vector<std::vector<size_t>> SplitIntoTracks(const std::vector<LabelledScan>& scans, int64_t max_gap_s) {
  std::vector<size_t> order(scans.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return std::tie(scans[a].phone_id, scans[a].user_id, scans[a].timestamp) <
           std::tie(scans[b].phone_id, scans[b].user_id, scans[b].timestamp);
  });
  std::vector<std::vector<size_t>> tracks;
  for (size_t k = 0; k < order.size(); ++k) {
    const LabelledScan& s = scans[order[k]];
    const bool fresh = k == 0 || [&] {
      const LabelledScan& last = scans[order[k - 1]];
      return last.phone_id != s.phone_id || last.user_id != s.user_id || s.timestamp - last.timestamp > max_gap_s;
    }();
    if (fresh) tracks.emplace_back();
    tracks.back().push_back(order[k]);
  }
  return tracks;
}

}  // namespace fabloc
