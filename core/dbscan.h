// DBSCAN over scan positions: groups the training scans taken at one location.
//
// The paper clusters with eps = 1 m and MinPts = 1; scans of different buildings or floors are
// never neighbours. A uniform grid of eps-sized cells keeps the neighbour search near O(n) instead
// of O(n^2).
#pragma once

#include <vector>

#include "core/scan.h"

namespace fabloc {

struct DbscanOptions {
  double eps_m = 1.0;  // neighbourhood radius (inclusive: distance <= eps)
  int min_pts = 1;     // a core point has at least min_pts points (itself included) within eps
};

// Returns a cluster id per location, numbered 0.. in order of each cluster's first point;
// -1 marks noise (impossible when min_pts <= 1).
std::vector<int> ClusterLocations(const std::vector<Location>& locations, const DbscanOptions& options);

}  // namespace fabloc
