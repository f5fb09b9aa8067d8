// Fitting and looking up the 68 % accuracy radius; see accuracy_calibration.h.
#include "core/accuracy_calibration.h"

#include <algorithm>
#include <cmath>

namespace fabloc {

double AccuracyCalibration::Radius(double key) const {
  if (radius_m.empty()) return 0.0;
  const size_t bin = static_cast<size_t>(std::upper_bound(key_edges.begin(), key_edges.end(), key) -
                                         key_edges.begin());
  if (bin + 1 == radius_m.size() && top_scale_key > 0.0 && key > top_scale_key) {
    return radius_m[bin] * (key / top_scale_key);
  }
  return radius_m[bin];
}

bool AccuracyCalibration::Valid() const {
  if (radius_m.empty()) return key_edges.empty() && top_scale_key == 0.0;
  if (radius_m.size() != key_edges.size() + 1) return false;
  for (size_t i = 0; i < key_edges.size(); ++i) {
    if (!std::isfinite(key_edges[i]) || (i > 0 && !(key_edges[i - 1] <= key_edges[i]))) return false;
  }
  for (double r : radius_m) {
    if (!std::isfinite(r) || !(r >= 0.0)) return false;
  }
  return std::isfinite(top_scale_key) && top_scale_key >= 0.0;
}

AccuracyCalibration AccuracyCalibration::Fit(std::vector<std::pair<double, double>> key_error, int bins,
                                             bool scale_top_bin, double min_radius) {
  AccuracyCalibration c;
  const size_t n = key_error.size();
  if (n == 0) return c;
  const size_t k = std::clamp<size_t>(n / kMinPerBin, 1, static_cast<size_t>(std::max(bins, 1)));
  std::sort(key_error.begin(), key_error.end());
  if (scale_top_bin) {
    const size_t first = (k - 1) * n / k;
    c.top_scale_key = std::max(key_error[first + (n - first) / 2].first, 0.0);
  }
  std::vector<double> errors;
  for (size_t b = 0; b < k; ++b) {
    const size_t first = b * n / k, last = (b + 1) * n / k;
    errors.clear();
    for (size_t i = first; i < last; ++i) {
      const double key = key_error[i].first;
      const double scale = b + 1 == k && c.top_scale_key > 0.0 ? std::max(1.0, key / c.top_scale_key) : 1.0;
      errors.push_back(key_error[i].second / scale);
    }
    // The smallest error that at least kCoverage of the bin's errors do not exceed.
    const size_t rank = static_cast<size_t>(std::ceil(kCoverage * static_cast<double>(errors.size()))) - 1;
    std::nth_element(errors.begin(), errors.begin() + static_cast<std::ptrdiff_t>(rank), errors.end());
    c.radius_m.push_back(std::max(errors[rank], min_radius));
    // The edge between this bin and the next: the midpoint of the keys on either side.
    if (b + 1 < k) c.key_edges.push_back(0.5 * (key_error[last - 1].first + key_error[last].first));
  }
  return c;
}

}  // namespace fabloc
