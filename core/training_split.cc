// The paper's cluster-then-draw training split; see training_split.h.
#include "core/training_split.h"

#include <algorithm>
#include <utility>

namespace fabloc {

uint64_t SplitMix64(uint64_t& state) {
  state += 0x9E3779B97F4A7C15ull;
  uint64_t z = state;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

uint64_t UniformBelow(uint64_t& state, uint64_t n) {
  if (n <= 1) return 0;
  // Reject the lowest (2^64 mod n) values so every residue is equally likely.
  uint64_t threshold = (0 - n) % n;
  while (true) {
    uint64_t r = SplitMix64(state);
    if (r >= threshold) return r % n;
  }
}

TrainingSplit SplitForTraining(const std::vector<LabelledScan>& scans, const SplitOptions& options) {
  std::vector<Location> locations;
  locations.reserve(scans.size());
  for (const LabelledScan& scan : scans) locations.push_back(scan.location);
  std::vector<int> labels = ClusterLocations(locations, options.clustering);

  // Noise points (possible when min_pts > 1) each become a cluster of their own, numbered after
  // the DBSCAN clusters in index order.
  int num_clusters = 0;
  for (int label : labels) num_clusters = std::max(num_clusters, label + 1);
  for (int& label : labels) {
    if (label < 0) label = num_clusters++;
  }
  std::vector<std::vector<size_t>> members(static_cast<size_t>(num_clusters));
  for (size_t i = 0; i < labels.size(); ++i) members[static_cast<size_t>(labels[i])].push_back(i);

  TrainingSplit split;
  split.num_clusters = num_clusters;
  size_t places_per_cluster = static_cast<size_t>(std::max(options.places_per_cluster, 0));
  uint64_t state = options.seed;
  for (int cluster = 0; cluster < num_clusters; ++cluster) {
    std::vector<size_t>& m = members[static_cast<size_t>(cluster)];
    for (size_t i = m.size(); i > 1; --i) {
      size_t j = static_cast<size_t>(UniformBelow(state, i));
      std::swap(m[i - 1], m[j]);
    }
    split.environment.push_back(m[0]);
    // A lone scan is both the environment sample and the place, so no location is lost.
    size_t first_place = m.size() == 1 ? 0 : 1;
    size_t last_place = std::min(m.size(), first_place + places_per_cluster);
    for (size_t p = first_place; p < last_place; ++p) {
      split.places.push_back(m[p]);
      split.place_cluster.push_back(cluster);
    }
  }
  return split;
}

}  // namespace fabloc
