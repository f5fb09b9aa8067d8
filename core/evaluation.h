// The metrics fabloc reports (the paper's section 6 and the standard ones) and the held-out splits
// that measure them honestly.
//
// score: building AND floor right; e_d: mean 2D error over the scans counted in score; building and
// floor hit rates; mean and 75th-percentile 2D error over all scans; the EvAAL/IPIN 2015 error
// (2D error + 4 m per floor of difference + 50 m for a wrong building).
#pragma once

#include <cstdint>
#include <vector>

#include "core/scan.h"

namespace fabloc {

struct EvalMetrics {
  size_t scans = 0;
  double score = 0.0;
  double e_d_m = 0.0;
  double building_accuracy = 0.0;
  double floor_accuracy = 0.0;
  double mean_error_m = 0.0;
  double p75_error_m = 0.0;
  double evaal_error_m = 0.0;
};

// Collects (truth, answer) pairs. Not thread-safe.
class MetricsAccumulator {
 public:
  void Add(const Location& truth, const Location& answer);
  EvalMetrics Finish() const;

 private:
  std::vector<double> errors_;
  size_t right_both_ = 0, right_building_ = 0, right_floor_ = 0;
  double error_right_sum_ = 0.0, evaal_sum_ = 0.0;
};

// Splits scans into (train, held-out) by whole users (USERID), or whole phones when fewer than two
// users are known, or by a seeded draw of scans when neither is known. Held-out groups are drawn
// with `seed` until at least `fraction` of the scans are held out. Returns indices.
struct HeldOutSplit {
  std::vector<size_t> train;
  std::vector<size_t> held_out;
};
HeldOutSplit SplitByUserOrPhone(const std::vector<LabelledScan>& scans, double fraction, uint64_t seed);
// The same draw over whole phones (PHONEID) only, for measuring robustness to unseen phones; by scans
// when fewer than two phones are known.
HeldOutSplit SplitByPhone(const std::vector<LabelledScan>& scans, double fraction, uint64_t seed);

}  // namespace fabloc
