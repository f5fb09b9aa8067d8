// Tests of Chow-Liu learning: mutual information, the spanning tree and its tables.
#include "core/chow_liu.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <utility>

namespace fabloc {
namespace {

using Samples = std::vector<std::vector<uint32_t>>;

// Samples from a known tree: feature 0 is the root; child equals its parent with probability `agree`.
Samples SampleTree(const std::vector<int>& parent, int n, double agree, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::bernoulli_distribution root(0.4), same(agree);
  Samples samples;
  for (int s = 0; s < n; ++s) {
    std::vector<int> z(parent.size());
    for (size_t i = 0; i < parent.size(); ++i) {
      z[i] = parent[i] < 0 ? root(rng) : (same(rng) ? z[parent[i]] : 1 - z[parent[i]]);
    }
    std::vector<uint32_t> set;
    for (size_t i = 0; i < z.size(); ++i)
      if (z[i]) set.push_back(static_cast<uint32_t>(i));
    samples.push_back(set);
  }
  return samples;
}

std::set<std::pair<int, int>> Edges(const std::vector<int32_t>& parent) {
  std::set<std::pair<int, int>> edges;
  for (size_t i = 0; i < parent.size(); ++i)
    if (parent[i] >= 0) edges.insert({std::min<int>(i, parent[i]), std::max<int>(i, parent[i])});
  return edges;
}

TEST(ChowLiuTest, RecoversKnownTree) {
  std::mt19937_64 rng(3);
  std::vector<int> parent(40, -1);
  for (size_t i = 1; i < parent.size(); ++i) parent[i] = static_cast<int>(rng() % i);  // parents come first
  Samples samples = SampleTree(parent, 20000, 0.88, 11);
  auto tree = LearnChowLiuTree(samples, 40, ChowLiuOptions());
  ASSERT_TRUE(tree.ok()) << tree.status().ToString();
  std::vector<int32_t> truth(parent.begin(), parent.end());
  EXPECT_EQ(Edges(tree->parent), Edges(truth));
  EXPECT_EQ(tree->num_edges, 39u);
}

TEST(ChowLiuTest, MutualInformationEqualsBruteForce) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 200; ++trial) {
    const double n = 50 + rng() % 500;
    const double na = rng() % static_cast<int>(n + 1), nb = rng() % static_cast<int>(n + 1);
    const double lo = std::max(0.0, na + nb - n), hi = std::min(na, nb);
    const double n11 = lo + (rng() % static_cast<int>(hi - lo + 1));
    const double a = 0.5;
    // Straight from the definition: smoothed joint cells, marginals summed from the joint.
    double cell[2][2] = {{n - na - nb + n11 + a, nb - n11 + a}, {na - n11 + a, n11 + a}};
    double total = n + 4 * a, mi = 0.0;
    for (int x = 0; x < 2; ++x)
      for (int y = 0; y < 2; ++y) {
        double px = (cell[x][0] + cell[x][1]) / total, py = (cell[0][y] + cell[1][y]) / total;
        double p = cell[x][y] / total;
        mi += p * std::log(p / (px * py));
      }
    EXPECT_NEAR(MutualInformation(n11, na, nb, n, a), mi, 1e-12);
  }
}

// Kruskal over every pair weighted by MutualInformation: the tree Prim must match in total weight.
TEST(ChowLiuTest, SpanningTreeIsMaximalAgainstBruteForce) {
  std::mt19937_64 rng(9);
  const uint32_t m = 24;
  Samples samples;
  for (int s = 0; s < 300; ++s) {
    std::vector<uint32_t> set;
    const bool group = rng() % 2;
    for (uint32_t f = 0; f < m; ++f)
      if (rng() % 100 < (group == (f % 3 == 0) ? 70u : 20u)) set.push_back(f);
    samples.push_back(set);
  }
  std::vector<double> count(m, 0.0);
  std::vector<std::vector<double>> both(m, std::vector<double>(m, 0.0));
  for (const auto& s : samples)
    for (uint32_t a : s) {
      count[a]++;
      for (uint32_t b : s) both[a][b]++;
    }
  auto weight = [&](uint32_t a, uint32_t b) {
    return MutualInformation(both[a][b], count[a], count[b], samples.size(), 0.5);
  };
  std::vector<std::tuple<double, uint32_t, uint32_t>> pairs;
  for (uint32_t a = 0; a < m; ++a)
    for (uint32_t b = a + 1; b < m; ++b) pairs.emplace_back(weight(a, b), a, b);
  std::sort(pairs.rbegin(), pairs.rend());
  std::vector<uint32_t> group(m);
  for (uint32_t i = 0; i < m; ++i) group[i] = i;
  auto find = [&](uint32_t x) { while (group[x] != x) x = group[x] = group[group[x]]; return x; };
  double best = 0.0;
  for (auto [w, a, b] : pairs) {
    if (find(a) != find(b)) group[find(a)] = find(b), best += w;
  }
  auto tree = LearnChowLiuTree(samples, m, ChowLiuOptions());
  ASSERT_TRUE(tree.ok());
  double got = 0.0;
  for (uint32_t i = 0; i < m; ++i)
    if (tree->parent[i] >= 0) got += weight(i, tree->parent[i]);
  EXPECT_NEAR(got, best, 1e-9);
}

TEST(ChowLiuTest, ConstantFeaturesAreIndependentRoots) {
  Samples samples = {{0, 2}, {2}, {0, 2}, {2, 3}};  // 1 never set, 2 always set
  auto tree = LearnChowLiuTree(samples, 4, ChowLiuOptions());
  ASSERT_TRUE(tree.ok());
  EXPECT_EQ(tree->parent[1], -1);
  EXPECT_EQ(tree->parent[2], -1);
  EXPECT_EQ(tree->num_edges, 1u);  // only features 0 and 3 vary
  EXPECT_NEAR(tree->marginal[1], 1.0 / 6.0, 1e-12);  // (0 + 1) / (4 + 2)
  EXPECT_NEAR(tree->marginal[2], 5.0 / 6.0, 1e-12);
}

TEST(ChowLiuTest, ConditionalsComeFromEdgeCounts) {
  Samples samples = {{0, 1}, {0, 1}, {0}, {}, {1}, {}};
  auto tree = LearnChowLiuTree(samples, 2, ChowLiuOptions());
  ASSERT_TRUE(tree.ok());
  ASSERT_EQ(tree->parent[1], 0);
  EXPECT_NEAR(tree->given_parent_on[1], (2 + 0.5) / (3 + 1.0), 1e-12);   // z1 given z0 = 1
  EXPECT_NEAR(tree->given_parent_off[1], (1 + 0.5) / (3 + 1.0), 1e-12);  // z1 given z0 = 0
}

TEST(ChowLiuTest, RejectsUnsortedOrOutOfRangeSamples) {
  EXPECT_EQ(LearnChowLiuTree({{2, 1}}, 4, ChowLiuOptions()).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(LearnChowLiuTree({{7}}, 4, ChowLiuOptions()).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(LearnChowLiuTree({}, 4, ChowLiuOptions()).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace fabloc
