// How trustworthy answers are, beyond where they land: the share of answers whose accuracy radius
// holds the truth (accuracy coverage) and how well the new-place probability tells scans taken in an
// unmapped area from scans taken in a mapped one (ROC AUC). `fabloc eval` reports both.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/scan.h"
#include "core/site_model.h"
#include "core/status.h"

namespace fabloc {

// A building and floor left out of training, to test the new-place signal ("B:F").
struct FloorId {
  int32_t building = 0;
  int32_t floor = 0;
};
StatusOr<FloorId> ParseFloorId(const std::string& text);

// The scans not taken on `floor`.
std::vector<LabelledScan> WithoutFloor(const std::vector<LabelledScan>& scans, const FloorId& floor);

// The ROC AUC of `scores` separating the `positive` entries from the others: the probability that a
// random positive scores above a random negative, ties counting one half. Unset without both.
std::optional<double> RocAuc(const std::vector<double>& scores, const std::vector<bool>& positive);

// Collects (truth, answer) pairs. Not thread-safe.
class AnswerQualityAccumulator {
 public:
  // `unmapped`: the floor left out of training, if any.
  explicit AnswerQualityAccumulator(std::optional<FloorId> unmapped = std::nullopt) : unmapped_(unmapped) {}
  void Add(const Location& truth, const LocalizeResult& answer);

  // Share of answers whose 2D error is at most their accuracy_m; unset when no answer had one.
  std::optional<double> accuracy_coverage() const;
  // Mean accuracy_m over the answers that had one.
  std::optional<double> mean_accuracy_m() const;
  // RocAuc of new_place_probability separating the scans on the unmapped floor from the rest.
  std::optional<double> new_place_auc() const;

 private:
  std::optional<FloorId> unmapped_;
  size_t with_radius_ = 0, covered_ = 0;
  double radius_sum_ = 0.0;
  std::vector<double> new_place_;
  std::vector<bool> on_unmapped_;
};

}  // namespace fabloc
