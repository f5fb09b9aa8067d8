// Tests for DBSCAN: agreement with a brute-force O(n^2) reference on random point sets, cluster
// numbering, building/floor separation and the inclusive eps.
#include "core/dbscan.h"

#include <algorithm>
#include <numeric>
#include <random>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace fabloc {
namespace {

using ::testing::ElementsAre;

Location At(double x, double y, int32_t building = 0, int32_t floor = 0) {
  Location l;
  l.building = building;
  l.floor = floor;
  l.x = x;
  l.y = y;
  return l;
}

bool Near(const Location& a, const Location& b, double eps) {
  double dx = a.x - b.x, dy = a.y - b.y;
  return a.building == b.building && a.floor == b.floor && dx * dx + dy * dy <= eps * eps;
}

// DBSCAN stated as a definition: core points within eps of each other form components; a component
// is created when its lowest-index core point is met; a non-core point joins the earliest-created
// component with a core point within eps. Ids then follow each cluster's lowest index.
std::vector<int> BruteForce(const std::vector<Location>& p, double eps, int min_pts) {
  const size_t n = p.size();
  std::vector<bool> core(n);
  for (size_t i = 0; i < n; ++i) {
    int count = 0;
    for (size_t j = 0; j < n; ++j) count += Near(p[i], p[j], eps);
    core[i] = count >= min_pts;
  }
  std::vector<size_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](size_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i + 1; j < n; ++j) {
      if (core[i] && core[j] && Near(p[i], p[j], eps)) parent[find(i)] = find(j);
    }
  }
  std::vector<int> creation(n, -1);  // per component root
  int created = 0;
  for (size_t i = 0; i < n; ++i) {
    if (core[i] && creation[find(i)] < 0) creation[find(i)] = created++;
  }
  std::vector<int> label(n, -1);
  for (size_t i = 0; i < n; ++i) {
    if (core[i]) {
      label[i] = creation[find(i)];
      continue;
    }
    for (size_t j = 0; j < n; ++j) {
      if (core[j] && Near(p[i], p[j], eps) && (label[i] < 0 || creation[find(j)] < label[i])) {
        label[i] = creation[find(j)];
      }
    }
  }
  std::vector<int> renumber(static_cast<size_t>(created), -1);
  int next = 0;
  for (int& l : label) {
    if (l < 0) continue;
    if (renumber[static_cast<size_t>(l)] < 0) renumber[static_cast<size_t>(l)] = next++;
    l = renumber[static_cast<size_t>(l)];
  }
  return label;
}

TEST(DbscanTest, MatchesBruteForceOnRandomPointSets) {
  std::mt19937_64 rng(12345);
  int trials_with_noise = 0;
  int trials_with_several_clusters = 0;
  for (int trial = 0; trial < 300; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    int n = static_cast<int>(rng() % 200);
    double extent = 2.0 + static_cast<double>(rng() % 30);
    bool on_lattice = trial % 2 == 0;  // lattice points put many pairs at exactly eps
    double eps = on_lattice ? static_cast<double>(1 + rng() % 3) : 0.3 + static_cast<double>(rng() % 100) / 40.0;
    int min_pts = 1 + static_cast<int>(rng() % 6);
    std::vector<Location> points;
    for (int i = 0; i < n; ++i) {
      double x, y;
      if (on_lattice) {
        x = static_cast<double>(rng() % static_cast<uint64_t>(extent)) - extent / 2;
        y = static_cast<double>(rng() % static_cast<uint64_t>(extent)) - extent / 2;
      } else {
        x = std::uniform_real_distribution<double>(-extent, extent)(rng);
        y = std::uniform_real_distribution<double>(-extent, extent)(rng);
      }
      points.push_back(At(x, y, static_cast<int32_t>(rng() % 2), static_cast<int32_t>(rng() % 2) - 1));
    }
    DbscanOptions options;
    options.eps_m = eps;
    options.min_pts = min_pts;
    std::vector<int> labels = ClusterLocations(points, options);
    ASSERT_EQ(labels, BruteForce(points, eps, min_pts)) << "n=" << n << " eps=" << eps << " min_pts=" << min_pts;
    trials_with_noise += std::count(labels.begin(), labels.end(), -1) > 0;
    trials_with_several_clusters += std::count(labels.begin(), labels.end(), 2) > 0;
  }
  // The random sets must exercise noise and multi-cluster cases, or the comparison proves little.
  EXPECT_GT(trials_with_noise, 30);
  EXPECT_GT(trials_with_several_clusters, 30);
}

TEST(DbscanTest, NumbersClustersByTheirFirstPoint) {
  std::vector<Location> points = {At(10, 0), At(0, 0), At(10.5, 0), At(50, 50), At(0.5, 0)};
  EXPECT_THAT(ClusterLocations(points, DbscanOptions{}), ElementsAre(0, 1, 0, 2, 1));
}

TEST(DbscanTest, BorderPointBeforeItsCoreStillNumbersItsCluster) {
  // Point 0 is a border point of the cluster whose core points come last.
  std::vector<Location> points = {At(0, 0),   At(100, 0), At(100.5, 0), At(101, 0),
                                  At(1, 0),   At(1.5, 0), At(2, 0)};
  DbscanOptions options;
  options.min_pts = 3;
  EXPECT_THAT(ClusterLocations(points, options), ElementsAre(0, 1, 1, 1, 0, 0, 0));
}

TEST(DbscanTest, NoiseAndBorderPointsWithMinPts) {
  // Cores 0-3 and 5-8; point 4 is within eps of a core of each (but not core) and joins the first
  // cluster; point 9 is noise.
  std::vector<Location> points = {At(0, 0),    At(0.1, 0),  At(0.2, 0),  At(0.4, 0), At(1.3, 0),
                                  At(2.2, 0),  At(2.35, 0), At(2.45, 0), At(2.5, 0), At(20, 0)};
  DbscanOptions options;
  options.min_pts = 4;
  EXPECT_THAT(ClusterLocations(points, options), ElementsAre(0, 0, 0, 0, 0, 1, 1, 1, 1, -1));
}

TEST(DbscanTest, BuildingsAndFloorsAreNeverNeighbours) {
  std::vector<Location> points = {At(0, 0, 0, 0), At(0, 0, 0, 1), At(0, 0, 1, 0), At(0.2, 0, 0, 0)};
  EXPECT_THAT(ClusterLocations(points, DbscanOptions{}), ElementsAre(0, 1, 2, 0));
}

TEST(DbscanTest, EpsIsInclusive) {
  std::vector<Location> points = {At(0, 0), At(3, 4)};
  DbscanOptions options;
  options.eps_m = 5.0;
  EXPECT_THAT(ClusterLocations(points, options), ElementsAre(0, 0));
  options.eps_m = 4.999;
  EXPECT_THAT(ClusterLocations(points, options), ElementsAre(0, 1));
}

TEST(DbscanTest, ChainsAcrossManyCells) {
  std::vector<Location> points;
  for (int i = 0; i < 1000; ++i) points.push_back(At(0.9 * i + 4864000.0, -7500.0 + 0.1 * i));
  std::vector<int> labels = ClusterLocations(points, DbscanOptions{});
  EXPECT_EQ(labels, std::vector<int>(points.size(), 0));
}

TEST(DbscanTest, EmptyInputGivesNoLabels) {
  EXPECT_TRUE(ClusterLocations({}, DbscanOptions{}).empty());
}

TEST(DbscanTest, ZeroEpsGroupsOnlyIdenticalPositions) {
  std::vector<Location> points = {At(1.5, 2), At(1.7, 2), At(1.5, 2)};
  DbscanOptions options;
  options.eps_m = 0.0;
  EXPECT_THAT(ClusterLocations(points, options), ElementsAre(0, 1, 0));
}

}  // namespace
}  // namespace fabloc
