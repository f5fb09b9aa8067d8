// The kNN baseline's position inside a site model, and its share of the default answer's.
//
// The posterior answer weighs places by fingerprint distances over thermometer levels, which
// quantize each RSSI to its bin (5 or 10 dB); the field's kNN baseline (knn.h) uses every training
// scan's raw RSSI. On WiFine's validation trajectories the two positions err differently (the
// answer's mean over the right floor 1.95 m, kNN's 1.89 m) and their blend errs less than either,
// so a model keeps its training scans' raw readings (compactly, for the model file) and the kNN
// database built from them. When the kNN answer names the answered building and floor, the
// position moves AnswerOptions::raw_knn_share of the way to kNN's; the share is fitted per site on
// held-out training users (tuning.h). The building, floor, confidence and new-place probability
// stay the answer's, unless kNN's floor vote moves the answer to its floor (knn_floor_vote.h).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/answer.h"
#include "core/features.h"
#include "core/knn.h"
#include "core/scan.h"
#include "core/status.h"

namespace fabloc {

// Training scans' readings with their access points as indices into the model's vocabulary: scan s
// holds entries [offsets[s], offsets[s + 1]) of `aps` and `rssi_dbm`.
struct KnnScans {
  std::vector<uint32_t> offsets{0};
  std::vector<uint32_t> aps;
  std::vector<float> rssi_dbm;
  std::vector<Location> locations;

  size_t size() const { return locations.size(); }
  // The readings of `scans` whose BSSID is in `vocabulary`.
  static KnnScans From(const std::vector<LabelledScan>& scans, const Vocabulary& vocabulary);
  // Offsets from 0, non-decreasing, ending at the readings' count, one per scan plus one; every
  // access point below `num_aps`, every RSSI and position finite. Names what is wrong.
  Status Validate(size_t num_aps) const;
  // The kNN database over these scans (knn.h's defaults), BSSIDs from `vocabulary`.
  StatusOr<std::shared_ptr<const KnnLocalizer>> BuildLocalizer(const Vocabulary& vocabulary) const;
  size_t MemoryBytes() const;
};

// Moves `answer` `share` of the way to `knn` when both name the same building and floor.
void BlendKnnPosition(const Location& knn, double share, Location* answer);

// Whether the answer of `options` uses the raw-RSSI kNN answer (its position share or its floor
// vote), so that a model keeps the kNN database and its file the training scans' readings.
bool UsesRawKnn(const AnswerOptions& options);

// The raw-RSSI kNN answer `knn` applied to the posterior answer `result`: its floor vote
// (knn_floor_vote.h, at options.knn_floor_weight), which may move the answer to kNN's floor and
// position, and otherwise options.raw_knn_share of kNN's position (BlendKnnPosition).
void ApplyKnnAnswer(const KnnAnswer& knn, const AnswerOptions& options, LocalizeResult* result);

}  // namespace fabloc
