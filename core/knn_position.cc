// The training scans' raw readings for the kNN position, and the blend; see knn_position.h.
#include "core/knn_position.h"

#include <cmath>
#include <string>

#include "core/knn_floor_vote.h"

namespace fabloc {

KnnScans KnnScans::From(const std::vector<LabelledScan>& scans, const Vocabulary& vocabulary) {
  KnnScans out;
  out.offsets.reserve(scans.size() + 1);
  out.locations.reserve(scans.size());
  for (const LabelledScan& s : scans) {
    for (const Reading& r : s.readings) {
      const int32_t ap = vocabulary.Find(r.bssid);
      if (ap < 0) continue;
      out.aps.push_back(static_cast<uint32_t>(ap));
      out.rssi_dbm.push_back(static_cast<float>(r.rssi_dbm));
    }
    out.offsets.push_back(static_cast<uint32_t>(out.aps.size()));
    out.locations.push_back(s.location);
  }
  // The readings' count is known only once they are filtered: drop what appending left over.
  out.aps.shrink_to_fit();
  out.rssi_dbm.shrink_to_fit();
  return out;
}

Status KnnScans::Validate(size_t num_aps) const {
  if (offsets.size() != locations.size() + 1 || offsets.front() != 0 || offsets.back() != aps.size() ||
      aps.size() != rssi_dbm.size()) {
    return Status::DataLoss("kNN scans: " + std::to_string(offsets.size()) + " offsets, " +
                            std::to_string(locations.size()) + " locations, " + std::to_string(aps.size()) +
                            " access points and " + std::to_string(rssi_dbm.size()) + " RSSI values do not agree");
  }
  for (size_t s = 0; s + 1 < offsets.size(); ++s) {
    if (offsets[s] > offsets[s + 1]) return Status::DataLoss("kNN scans: offsets decrease at scan " + std::to_string(s));
  }
  for (size_t i = 0; i < aps.size(); ++i) {
    if (aps[i] >= num_aps || !std::isfinite(rssi_dbm[i])) {
      return Status::DataLoss("kNN scans: reading " + std::to_string(i) + " has access point " +
                              std::to_string(aps[i]) + " of " + std::to_string(num_aps) + " or a non-finite RSSI");
    }
  }
  for (size_t s = 0; s < locations.size(); ++s) {
    if (!std::isfinite(locations[s].x) || !std::isfinite(locations[s].y)) {
      return Status::DataLoss("kNN scans: scan " + std::to_string(s) + " has a non-finite position");
    }
  }
  return Status::Ok();
}

StatusOr<std::shared_ptr<const KnnLocalizer>> KnnScans::BuildLocalizer(const Vocabulary& vocabulary) const {
  std::vector<LabelledScan> scans(size());
  for (size_t s = 0; s < scans.size(); ++s) {
    scans[s].location = locations[s];
    for (uint32_t i = offsets[s]; i < offsets[s + 1]; ++i) {
      scans[s].readings.push_back(Reading{vocabulary.bssids()[aps[i]], rssi_dbm[i]});
    }
  }
  auto knn = KnnLocalizer::Build(scans, KnnOptions());
  if (!knn.ok()) return knn.status();
  return std::shared_ptr<const KnnLocalizer>(std::move(knn).value());
}

size_t KnnScans::MemoryBytes() const {
  return offsets.capacity() * sizeof(uint32_t) + aps.capacity() * sizeof(uint32_t) +
         rssi_dbm.capacity() * sizeof(float) + locations.capacity() * sizeof(Location);
}

void BlendKnnPosition(const Location& knn, double share, Location* answer) {
  if (knn.building != answer->building || knn.floor != answer->floor) return;
  answer->x = (1.0 - share) * answer->x + share * knn.x;
  answer->y = (1.0 - share) * answer->y + share * knn.y;
}

bool UsesRawKnn(const AnswerOptions& options) {
  return options.raw_knn_share > 0.0 || options.knn_floor_weight > 0.0;
}

void ApplyKnnAnswer(const KnnAnswer& knn, const AnswerOptions& options, LocalizeResult* result) {
  if (VoteKnnFloor(knn, options.knn_floor_weight, result)) return;
  BlendKnnPosition(knn.location, options.raw_knn_share, &result->location);
}

}  // namespace fabloc
