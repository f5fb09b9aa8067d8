// The paper's training protocol: which scans train the Chow-Liu tree and which become places.
//
// Scans are clustered by position (DBSCAN); a cluster wider than `max_cluster_extent_m` (a walked
// survey, whose scans 1.5 m apart chain a whole corridor into one DBSCAN cluster) is cut into square
// cells of that side, so that the places keep following the survey. From each cluster one scan,
// drawn at random, joins the "environment" set that trains the Chow-Liu tree, and up to
// `places_per_cluster` others become the place database (every other scan of a cell: a walked
// survey does not repeat a position). A cluster of a single scan gives that scan to both sets, so no location is lost.
// Draws come from a seeded generator with a portable algorithm: a seed reproduces the split bit
// for bit on every platform.
#pragma once

#include <cstdint>
#include <vector>

#include "core/dbscan.h"
#include "core/scan.h"

namespace fabloc {

struct SplitOptions {
  DbscanOptions clustering;
  int places_per_cluster = 10;
  // Clusters whose bounding box is wider or taller than this are cut into cells of this side.
  // Surveys that stand still at reference points (UJIIndoorLoc: at most 1.4 m) are left as DBSCAN
  // found them, so the paper's protocol is unchanged there. Not finite or <= 0: never cut.
  double max_cluster_extent_m = 2.0;
  uint64_t seed = 1;
};

struct TrainingSplit {
  std::vector<size_t> environment;   // indices into the scans, one per cluster
  std::vector<size_t> places;        // indices into the scans
  std::vector<int> place_cluster;    // cluster id of each entry of `places`
  int num_clusters = 0;
};

TrainingSplit SplitForTraining(const std::vector<LabelledScan>& scans, const SplitOptions& options);

// A small portable PRNG step (SplitMix64) and an unbiased draw in [0, n), used wherever fabloc
// needs reproducible randomness independent of the standard library's distributions.
uint64_t SplitMix64(uint64_t& state);
uint64_t UniformBelow(uint64_t& state, uint64_t n);

}  // namespace fabloc
