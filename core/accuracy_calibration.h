// The accuracy radius of an answer: the radius in metres around the answered position that holds
// the true position 68 % of the time (the meaning of Android's Location.getAccuracy).
//
// An answer's error grows with how spread out the places it averaged are, so the radius is looked up
// by that spread: held-out training scans (users, phones or trajectories the calibration model did
// not see) are answered, sorted by spread into a few equally populated bins, and each bin's radius is
// the 68th percentile of its errors. An answer mode without a spread (top-1) uses one bin.
#pragma once

#include <cstddef>
#include <utility>
#include <vector>

namespace fabloc {

struct AccuracyCalibration {
  // The share of held-out errors each bin's radius covers.
  static constexpr double kCoverage = 0.68;

  std::vector<double> spread_edges;  // ascending bin edges, one fewer than radius_m
  std::vector<double> radius_m;      // per bin; empty = not calibrated (radius 0, "unknown")

  // The radius for an answer whose averaged places have this spread (m); 0 when not calibrated.
  double Radius(double spread_m) const;

  // Valid shape: radius_m.size() == spread_edges.size() + 1 (or both empty), edges ascending and
  // finite, radii finite and >= 0.
  bool Valid() const;

  // Fits `bins` equally populated spread bins (fewer when there are fewer than kMinPerBin samples
  // per bin) to (spread, 2D error) pairs of held-out answers. No samples: not calibrated.
  static AccuracyCalibration Fit(std::vector<std::pair<double, double>> spread_error, int bins);

  static constexpr size_t kMinPerBin = 50;
  // No radius is fitted below this: answers are averages of surveyed positions, never exact, and a
  // radius of 0 reads as "unknown".
  static constexpr double kMinRadiusM = 1.0;
};

}  // namespace fabloc
