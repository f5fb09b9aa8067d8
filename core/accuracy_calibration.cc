// Fitting and looking up the 68 % accuracy radius; see accuracy_calibration.h.
#include "core/accuracy_calibration.h"

#include <algorithm>
#include <cmath>

namespace fabloc {

double AccuracyCalibration::Radius(double spread_m) const {
  if (radius_m.empty()) return 0.0;
  const size_t bin = static_cast<size_t>(std::upper_bound(spread_edges.begin(), spread_edges.end(), spread_m) -
                                         spread_edges.begin());
  return radius_m[bin];
}

bool AccuracyCalibration::Valid() const {
  if (radius_m.empty()) return spread_edges.empty();
  if (radius_m.size() != spread_edges.size() + 1) return false;
  for (size_t i = 0; i < spread_edges.size(); ++i) {
    if (!std::isfinite(spread_edges[i]) || (i > 0 && !(spread_edges[i - 1] <= spread_edges[i]))) return false;
  }
  for (double r : radius_m) {
    if (!std::isfinite(r) || !(r >= 0.0)) return false;
  }
  return true;
}

AccuracyCalibration AccuracyCalibration::Fit(std::vector<std::pair<double, double>> spread_error, int bins) {
  AccuracyCalibration c;
  const size_t n = spread_error.size();
  if (n == 0) return c;
  const size_t k = std::clamp<size_t>(n / kMinPerBin, 1, static_cast<size_t>(std::max(bins, 1)));
  std::sort(spread_error.begin(), spread_error.end());
  std::vector<double> errors;
  for (size_t b = 0; b < k; ++b) {
    const size_t first = b * n / k, last = (b + 1) * n / k;
    errors.clear();
    for (size_t i = first; i < last; ++i) errors.push_back(spread_error[i].second);
    // The smallest error that at least kCoverage of the bin's errors do not exceed.
    const size_t rank = static_cast<size_t>(std::ceil(kCoverage * static_cast<double>(errors.size()))) - 1;
    std::nth_element(errors.begin(), errors.begin() + static_cast<std::ptrdiff_t>(rank), errors.end());
    c.radius_m.push_back(std::max(errors[rank], kMinRadiusM));
    // The edge between this bin and the next: the midpoint of the spreads on either side.
    if (b + 1 < k) c.spread_edges.push_back(0.5 * (spread_error[last - 1].first + spread_error[last].first));
  }
  return c;
}

}  // namespace fabloc
