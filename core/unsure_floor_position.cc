// Moving an unsure floor's position toward the building's voters; see unsure_floor_position.h.
#include "core/unsure_floor_position.h"

namespace fabloc {

void MoveUnsureFloorPosition(const PlaceDatabase& places, const std::vector<std::pair<double, uint32_t>>& voters,
                             int32_t building, double floor_share, const AnswerOptions& options,
                             LocalizeResult* result) {
  if (!(floor_share < options.unsure_floor_share)) return;
  double wx = 0.0, wy = 0.0, wsum = 0.0;
  for (const auto& [negative_distance, p] : voters) {
    const Location& at = places.location(p);
    if (at.building != building) continue;
    const double w = 1.0 / (-negative_distance + 1e-6);
    wx += w * at.x;
    wy += w * at.y;
    wsum += w;
  }
  if (!(wsum > 0.0)) return;
  const double s = options.unsure_floor_knn_share;
  result->location.x = (1.0 - s) * result->location.x + s * (wx / wsum);
  result->location.y = (1.0 - s) * result->location.y + s * (wy / wsum);
}

}  // namespace fabloc
