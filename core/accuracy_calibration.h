// The accuracy radius of an answer: the radius in metres around the answered position that holds
// the true position 68 % of the time (the meaning of Android's Location.getAccuracy).
//
// The radius is looked up by a measure of the answer's uncertainty known when it is given (its key):
// held-out training scans (users, phones or trajectories the calibration model did not see) are
// answered, sorted by the key into a few equally populated bins, and each bin's radius is the 68th
// percentile of its errors (a per-bin conformal quantile). The keys (answer.h): the fingerprint
// distance from the scan to its nearest place (how well the survey explains the scan: a user or
// phone whose scans the survey explains less well errs more, and the bins follow it), or the spread
// of the places an answer averaged (tracked answers, model files before version 9). An answer mode
// without a key (top-1) uses one bin.
//
// The top bin is open-ended: a scan further from every place than any calibration scan was (a
// phone, a day or a walk unlike the survey's: WiFine's test trajectories) errs more than the bin's
// scans did. A fit with `scale_top_bin` therefore scales the top bin's radius by the key past the
// bin's median key (a radius proportional to the distance from the survey), and calibrates the
// bin's 68th percentile on errors divided by that same scale, so that the bin still covers 68 % of
// its held-out errors.
#pragma once

#include <cstddef>
#include <utility>
#include <vector>

namespace fabloc {

struct AccuracyCalibration {
  // The share of held-out errors each bin's radius covers.
  static constexpr double kCoverage = 0.68;

  std::vector<double> key_edges;  // ascending bin edges of the key, one fewer than radius_m
  std::vector<double> radius_m;   // per bin; empty = not calibrated (radius 0, "unknown")
  // The top bin's radius is radius_m.back() * max(1, key / top_scale_key); 0 = not scaled.
  double top_scale_key = 0.0;

  bool calibrated() const { return !radius_m.empty(); }
  // The radius for an answer with this key; 0 when not calibrated.
  double Radius(double key) const;

  // Valid shape: radius_m.size() == key_edges.size() + 1 (or both empty), edges ascending and
  // finite, radii finite and >= 0, top_scale_key finite and >= 0.
  bool Valid() const;

  // Fits `bins` equally populated key bins (fewer when there are fewer than kMinPerBin samples per
  // bin) to (key, 2D error) pairs of held-out answers, the top bin scaled as above when
  // `scale_top_bin` (and its median key is above 0), no radius below `min_radius`. No samples: not
  // calibrated.
  static AccuracyCalibration Fit(std::vector<std::pair<double, double>> key_error, int bins,
                                 bool scale_top_bin = false, double min_radius = kMinRadiusM);

  static constexpr size_t kMinPerBin = 50;
  // No radius is fitted below this: answers are averages of surveyed positions, never exact, and a
  // radius of 0 reads as "unknown".
  static constexpr double kMinRadiusM = 1.0;
};

}  // namespace fabloc
