// The paper's cluster-then-draw training split; see training_split.h.
#include "core/training_split.h"

#include <algorithm>
#include <cmath>
#include <map>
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

namespace {

// Cuts every cluster of `members` wider than `extent` into cells of side `extent` (absolute grid,
// cell of floor(x / extent), floor(y / extent)). The first cell, in order of its first member, keeps
// the cluster's id; the others are appended in that order. Clusters within the bound keep their
// members and id, so a survey without wide clusters splits exactly as before.
// `cut` receives, per cluster after the cut, whether it is a cell of a cut cluster.
void CutWideClusters(const std::vector<LabelledScan>& scans, double extent,
                     std::vector<std::vector<size_t>>* members, std::vector<bool>* cut) {
  cut->assign(members->size(), false);
  if (!(extent > 0.0) || !std::isfinite(extent)) return;
  const size_t original = members->size();
  for (size_t c = 0; c < original; ++c) {
    std::vector<size_t>& m = (*members)[c];
    double lo_x = INFINITY, hi_x = -INFINITY, lo_y = INFINITY, hi_y = -INFINITY;
    for (size_t i : m) {
      const Location& l = scans[i].location;
      lo_x = std::min(lo_x, l.x), hi_x = std::max(hi_x, l.x);
      lo_y = std::min(lo_y, l.y), hi_y = std::max(hi_y, l.y);
    }
    if (!(hi_x - lo_x > extent || hi_y - lo_y > extent)) continue;
    std::map<std::pair<double, double>, size_t> cell_index;
    std::vector<std::vector<size_t>> cells;
    for (size_t i : m) {
      const Location& l = scans[i].location;
      const std::pair<double, double> key{std::floor(l.x / extent), std::floor(l.y / extent)};
      auto [it, fresh] = cell_index.emplace(key, cells.size());
      if (fresh) cells.emplace_back();
      cells[it->second].push_back(i);
    }
    m = std::move(cells[0]);
    (*cut)[c] = true;
    for (size_t k = 1; k < cells.size(); ++k) members->push_back(std::move(cells[k])), cut->push_back(true);
  }
}

}  // namespace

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
  std::vector<bool> cell;
  CutWideClusters(scans, options.max_cluster_extent_m, &members, &cell);
  num_clusters = static_cast<int>(members.size());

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
    // The cap balances reference points surveyed many times over; a cell of a walked survey holds
    // scans of different walks at different positions, every one a place of its own.
    size_t last_place = cell[static_cast<size_t>(cluster)] ? m.size() : std::min(m.size(), first_place + places_per_cluster);
    for (size_t p = first_place; p < last_place; ++p) {
      split.places.push_back(m[p]);
      split.place_cluster.push_back(cluster);
    }
  }
  return split;
}

}  // namespace fabloc
