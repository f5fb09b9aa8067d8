// Metrics and held-out splits; see evaluation.h.
#include "core/evaluation.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <set>

#include "core/training_split.h"

namespace fabloc {

void MetricsAccumulator::Add(const Location& truth, const Location& answer) {
  const double error = std::hypot(truth.x - answer.x, truth.y - answer.y);
  const bool building = truth.building == answer.building, floor = truth.floor == answer.floor;
  errors_.push_back(error);
  right_building_ += building;
  right_floor_ += floor;
  if (building && floor) {
    ++right_both_;
    error_right_sum_ += error;
  }
  evaal_sum_ += error + 4.0 * std::abs(truth.floor - answer.floor) + (building ? 0.0 : 50.0);
}

EvalMetrics MetricsAccumulator::Finish() const {
  EvalMetrics m;
  m.scans = errors_.size();
  if (errors_.empty()) return m;
  const double n = static_cast<double>(errors_.size());
  m.score = right_both_ / n;
  m.e_d_m = right_both_ ? error_right_sum_ / right_both_ : 0.0;
  m.building_accuracy = right_building_ / n;
  m.floor_accuracy = right_floor_ / n;
  double sum = 0.0;
  for (double e : errors_) sum += e;
  m.mean_error_m = sum / n;
  std::vector<double> sorted = errors_;
  const size_t rank = static_cast<size_t>(std::ceil(0.75 * n)) - 1;
  std::nth_element(sorted.begin(), sorted.begin() + rank, sorted.end());
  m.p75_error_m = sorted[rank];
  m.evaal_error_m = evaal_sum_ / n;
  return m;
}

namespace {

HeldOutSplit SplitByGroup(const std::vector<LabelledScan>& scans, double fraction, uint64_t seed, bool users_first) {
  std::set<int32_t> users, phones;
  for (const LabelledScan& s : scans) {
    if (s.user_id >= 0) users.insert(s.user_id);
    if (s.phone_id >= 0) phones.insert(s.phone_id);
  }
  const bool by_user = users_first && users.size() >= 2;
  const bool by_phone = !by_user && phones.size() >= 2;
  auto group_of = [&](size_t i) -> int64_t {
    if (by_user) return scans[i].user_id;
    if (by_phone) return scans[i].phone_id;
    return static_cast<int64_t>(i);
  };
  std::map<int64_t, size_t> group_size;
  for (size_t i = 0; i < scans.size(); ++i) ++group_size[group_of(i)];
  std::vector<int64_t> groups;
  for (const auto& [g, n] : group_size) groups.push_back(g);
  uint64_t state = seed;
  for (size_t i = groups.size(); i > 1; --i) std::swap(groups[i - 1], groups[UniformBelow(state, i)]);
  std::set<int64_t> held;
  size_t held_scans = 0;
  const size_t wanted = static_cast<size_t>(std::ceil(fraction * scans.size()));
  for (int64_t g : groups) {
    if (held_scans >= wanted || held.size() + 1 >= groups.size()) break;
    held.insert(g);
    held_scans += group_size[g];
  }
  HeldOutSplit split;
  for (size_t i = 0; i < scans.size(); ++i) (held.count(group_of(i)) ? split.held_out : split.train).push_back(i);
  return split;
}

}  // namespace

HeldOutSplit SplitByUserOrPhone(const std::vector<LabelledScan>& scans, double fraction, uint64_t seed) {
  return SplitByGroup(scans, fraction, seed, true);
}

HeldOutSplit SplitByPhone(const std::vector<LabelledScan>& scans, double fraction, uint64_t seed) {
  return SplitByGroup(scans, fraction, seed, false);
}

}  // namespace fabloc
