// Chow-Liu trees: the maximum-mutual-information spanning tree over binary features.
//
// From training samples (each a sorted list of the features it sets) this estimates smoothed
// marginals and pairwise joints, weighs every pair of features that vary in training by its mutual
// information, and keeps the maximum spanning tree (dense O(V^2) Prim, co-occurrences counted one
// tree row at a time from the samples, so memory stays O(V + nnz)). Features that never vary carry no
// information and become independent roots instead of 65 million zero-weight pairs.
#pragma once

#include <cstdint>
#include <vector>

#include "core/status.h"

namespace fabloc {

struct ChowLiuOptions {
  // Additive count per cell of each 2x2 joint table (and so 2x per marginal cell).
  double smoothing = 0.5;
  int threads = 0;  // 0 = every core
};

// A forest over features: every feature has a parent, or -1 for a root. Immutable value.
struct ChowLiuTree {
  uint32_t num_samples = 0;
  std::vector<int32_t> parent;
  std::vector<double> marginal;      // p(z_i = 1)
  std::vector<double> given_parent_off;  // p(z_i = 1 | z_parent = 0); marginal for roots
  std::vector<double> given_parent_on;   // p(z_i = 1 | z_parent = 1); marginal for roots
  uint32_t num_edges = 0;

  size_t num_features() const { return parent.size(); }
};

// `samples[s]` lists the features sample s sets, ascending, each < num_features.
StatusOr<ChowLiuTree> LearnChowLiuTree(const std::vector<std::vector<uint32_t>>& samples,
                                       uint32_t num_features, const ChowLiuOptions& options);

// Mutual information (nats) of two binary variables from counts: n11 samples set both, na set the
// first, nb the second, of n; with `smoothing` added to each joint cell.
double MutualInformation(double n11, double na, double nb, double n, double smoothing);

}  // namespace fabloc
