// Accuracy coverage and the new-place ROC AUC; see answer_quality.h.
#include "core/answer_quality.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numeric>

namespace fabloc {

StatusOr<FloorId> ParseFloorId(const std::string& text) {
  const size_t colon = text.find(':');
  auto bad = [&] { return Status::InvalidArgument("floor \"" + text + "\" is not BUILDING:FLOOR (e.g. 0:2)"); };
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size()) return bad();
  const std::string b = text.substr(0, colon), f = text.substr(colon + 1);
  char* end = nullptr;
  const long building = std::strtol(b.c_str(), &end, 10);
  if (*end != '\0') return bad();
  const long floor = std::strtol(f.c_str(), &end, 10);
  if (*end != '\0') return bad();
  if (building < INT32_MIN || building > INT32_MAX || floor < INT32_MIN || floor > INT32_MAX) return bad();
  return FloorId{static_cast<int32_t>(building), static_cast<int32_t>(floor)};
}

std::vector<LabelledScan> WithoutFloor(const std::vector<LabelledScan>& scans, const FloorId& floor) {
  std::vector<LabelledScan> kept;
  for (const LabelledScan& s : scans) {
    if (s.location.building != floor.building || s.location.floor != floor.floor) kept.push_back(s);
  }
  return kept;
}

std::optional<double> RocAuc(const std::vector<double>& scores, const std::vector<bool>& positive) {
  std::vector<size_t> order(scores.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return scores[a] < scores[b]; });
  // Mann-Whitney: the sum of the positives' ranks (ties share their mean rank).
  double positive_rank_sum = 0.0;
  size_t positives = 0;
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j < order.size() && scores[order[j]] == scores[order[i]]) ++j;
    const double mean_rank = 0.5 * static_cast<double>(i + 1 + j);
    for (size_t k = i; k < j; ++k) {
      if (positive[order[k]]) positive_rank_sum += mean_rank, ++positives;
    }
    i = j;
  }
  const size_t negatives = scores.size() - positives;
  if (positives == 0 || negatives == 0) return std::nullopt;
  const double p = static_cast<double>(positives);
  return (positive_rank_sum - p * (p + 1.0) / 2.0) / (p * static_cast<double>(negatives));
}

void AnswerQualityAccumulator::Add(const Location& truth, const LocalizeResult& answer) {
  if (answer.accuracy_m > 0.0) {
    ++with_radius_;
    radius_sum_ += answer.accuracy_m;
    covered_ += std::hypot(truth.x - answer.location.x, truth.y - answer.location.y) <= answer.accuracy_m;
  }
  if (unmapped_) {
    new_place_.push_back(answer.new_place_probability);
    on_unmapped_.push_back(truth.building == unmapped_->building && truth.floor == unmapped_->floor);
  }
}

std::optional<double> AnswerQualityAccumulator::accuracy_coverage() const {
  if (with_radius_ == 0) return std::nullopt;
  return static_cast<double>(covered_) / static_cast<double>(with_radius_);
}

std::optional<double> AnswerQualityAccumulator::mean_accuracy_m() const {
  if (with_radius_ == 0) return std::nullopt;
  return radius_sum_ / static_cast<double>(with_radius_);
}

std::optional<double> AnswerQualityAccumulator::new_place_auc() const {
  if (!unmapped_) return std::nullopt;
  return RocAuc(new_place_, on_unmapped_);
}

}  // namespace fabloc
