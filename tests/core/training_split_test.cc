// Tests for the training split: reproducibility, its per-cluster invariants, and the portable
// generator it draws from.
#include "core/training_split.h"

#include <algorithm>
#include <map>
#include <random>
#include <set>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace fabloc {
namespace {

using ::testing::ElementsAre;

LabelledScan ScanAt(double x, double y, int32_t building = 0, int32_t floor = 0) {
  LabelledScan s;
  s.location.building = building;
  s.location.floor = floor;
  s.location.x = x;
  s.location.y = y;
  return s;
}

// Locations 5 m apart, each with a random number (1..15) of scans within 0.3 m of it, shuffled.
std::vector<LabelledScan> SyntheticSite(uint64_t seed, int locations) {
  std::mt19937_64 rng(seed);
  std::vector<LabelledScan> scans;
  for (int l = 0; l < locations; ++l) {
    int count = 1 + static_cast<int>(rng() % 15);
    for (int c = 0; c < count; ++c) {
      double jitter = static_cast<double>(rng() % 100) / 1000.0;
      scans.push_back(ScanAt(5.0 * (l % 10) + jitter, 5.0 * (l / 10) + jitter, l % 2, l % 3));
    }
  }
  std::shuffle(scans.begin(), scans.end(), rng);
  return scans;
}

std::vector<Location> LocationsOf(const std::vector<LabelledScan>& scans) {
  std::vector<Location> out;
  for (const LabelledScan& s : scans) out.push_back(s.location);
  return out;
}

void ExpectSplitInvariants(const std::vector<LabelledScan>& scans, const SplitOptions& options,
                           const TrainingSplit& split) {
  std::vector<int> labels = ClusterLocations(LocationsOf(scans), options.clustering);
  std::map<int, std::vector<size_t>> members;
  for (size_t i = 0; i < labels.size(); ++i) members[labels[i]].push_back(i);
  ASSERT_EQ(members.count(-1), 0u) << "use min_pts 1 here";
  ASSERT_EQ(split.num_clusters, static_cast<int>(members.size()));
  ASSERT_EQ(split.environment.size(), members.size());
  ASSERT_EQ(split.places.size(), split.place_cluster.size());

  for (size_t c = 0; c < split.environment.size(); ++c) {
    EXPECT_EQ(labels[split.environment[c]], static_cast<int>(c)) << "environment in cluster order";
  }
  std::set<size_t> environment(split.environment.begin(), split.environment.end());
  std::set<size_t> places(split.places.begin(), split.places.end());
  EXPECT_EQ(places.size(), split.places.size()) << "a scan is a place at most once";
  std::map<int, size_t> places_per_cluster;
  for (size_t p = 0; p < split.places.size(); ++p) {
    ASSERT_LT(split.places[p], scans.size());
    EXPECT_EQ(labels[split.places[p]], split.place_cluster[p]);
    ++places_per_cluster[split.place_cluster[p]];
  }
  for (const auto& [cluster, m] : members) {
    size_t expected = m.size() == 1 ? 1 : std::min<size_t>(m.size() - 1, options.places_per_cluster);
    EXPECT_EQ(places_per_cluster[cluster], expected) << "cluster " << cluster << " of " << m.size();
    if (m.size() == 1) {
      EXPECT_TRUE(environment.count(m[0]) && places.count(m[0])) << "a lone scan goes to both sets";
    } else {
      for (size_t i : m) EXPECT_FALSE(environment.count(i) && places.count(i)) << "scan " << i;
    }
  }
}

TEST(TrainingSplitTest, EveryClusterGivesOneEnvironmentScanAndBoundedPlaces) {
  std::vector<LabelledScan> scans = SyntheticSite(3, 60);
  for (int places_per_cluster : {1, 3, 10, 100}) {
    SCOPED_TRACE("places_per_cluster " + std::to_string(places_per_cluster));
    SplitOptions options;
    options.places_per_cluster = places_per_cluster;
    options.seed = 99;
    ExpectSplitInvariants(scans, options, SplitForTraining(scans, options));
  }
}

TEST(TrainingSplitTest, SameSeedSameSplit) {
  std::vector<LabelledScan> scans = SyntheticSite(4, 80);
  SplitOptions options;
  options.places_per_cluster = 4;
  options.seed = 2024;
  TrainingSplit a = SplitForTraining(scans, options);
  TrainingSplit b = SplitForTraining(scans, options);
  EXPECT_EQ(a.environment, b.environment);
  EXPECT_EQ(a.places, b.places);
  EXPECT_EQ(a.place_cluster, b.place_cluster);
  EXPECT_EQ(a.num_clusters, b.num_clusters);
}

TEST(TrainingSplitTest, DifferentSeedsDiffer) {
  std::vector<LabelledScan> scans = SyntheticSite(5, 80);
  SplitOptions options;
  options.places_per_cluster = 4;
  options.seed = 1;
  TrainingSplit a = SplitForTraining(scans, options);
  options.seed = 2;
  TrainingSplit b = SplitForTraining(scans, options);
  EXPECT_NE(a.environment, b.environment);
  EXPECT_NE(a.places, b.places);
  EXPECT_EQ(a.num_clusters, b.num_clusters);
}

TEST(TrainingSplitTest, ShuffleIsFisherYatesOnOneSplitMixState) {
  // One cluster of four scans: the draw order is pinned so a seed reproduces models everywhere.
  std::vector<LabelledScan> scans = {ScanAt(0, 0), ScanAt(0.1, 0), ScanAt(0.2, 0), ScanAt(0.3, 0)};
  SplitOptions options;
  options.places_per_cluster = 10;
  options.seed = 77;
  uint64_t state = options.seed;
  std::vector<size_t> order = {0, 1, 2, 3};
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[UniformBelow(state, i)]);
  TrainingSplit split = SplitForTraining(scans, options);
  EXPECT_THAT(split.environment, ElementsAre(order[0]));
  EXPECT_THAT(split.places, ElementsAre(order[1], order[2], order[3]));
  EXPECT_THAT(split.place_cluster, ElementsAre(0, 0, 0));
}

TEST(TrainingSplitTest, NoisePointsBecomeClustersOfTheirOwn) {
  // With min_pts 3, scans 0-2 form a cluster and the two far scans are noise.
  std::vector<LabelledScan> scans = {ScanAt(0, 0), ScanAt(50, 0), ScanAt(0.2, 0), ScanAt(0.4, 0), ScanAt(90, 0)};
  SplitOptions options;
  options.clustering.min_pts = 3;
  options.places_per_cluster = 5;
  TrainingSplit split = SplitForTraining(scans, options);
  EXPECT_EQ(split.num_clusters, 3);
  ASSERT_EQ(split.environment.size(), 3u);
  EXPECT_THAT(std::vector<size_t>(split.environment.begin() + 1, split.environment.end()), ElementsAre(1, 4));
  std::multiset<size_t> places(split.places.begin(), split.places.end());
  EXPECT_EQ(places.count(1), 1u);
  EXPECT_EQ(places.count(4), 1u);
  EXPECT_EQ(split.places.size(), 4u);  // two of the cluster of three, plus both noise scans
}

TEST(TrainingSplitTest, EmptyInputGivesEmptySplit) {
  TrainingSplit split = SplitForTraining({}, SplitOptions{});
  EXPECT_EQ(split.num_clusters, 0);
  EXPECT_TRUE(split.environment.empty());
  EXPECT_TRUE(split.places.empty());
}

TEST(SplitMix64Test, MatchesTheReferenceSequence) {
  // Reference outputs of SplitMix64 from state 0 (Steele, Lea and Flood 2014; Vigna's splitmix64.c).
  uint64_t state = 0;
  EXPECT_EQ(SplitMix64(state), 0xE220A8397B1DCDAFull);
  EXPECT_EQ(SplitMix64(state), 0x6E789E6AA1B965F4ull);
  EXPECT_EQ(SplitMix64(state), 0x06C45D188009454Full);
}

TEST(UniformBelowTest, StaysInRangeAndIsRoughlyUniform) {
  uint64_t state = 42;
  std::vector<int> counts(3);
  for (int i = 0; i < 30000; ++i) {
    uint64_t v = UniformBelow(state, 3);
    ASSERT_LT(v, 3u);
    ++counts[v];
  }
  for (int c : counts) EXPECT_NEAR(c, 10000, 500);
  EXPECT_EQ(UniformBelow(state, 1), 0u);
}

TEST(UniformBelowTest, RejectsTheBiasedTail) {
  // n = 2/3 of 2^64: plain modulo would put two thirds of the draws below n / 2; with rejection
  // half of them fall on either side.
  const uint64_t n = 0xAAAAAAAAAAAAAAAAull;
  uint64_t state = 7;
  int low = 0;
  for (int i = 0; i < 4000; ++i) {
    uint64_t v = UniformBelow(state, n);
    ASSERT_LT(v, n);
    low += v < n / 2;
  }
  EXPECT_NEAR(low, 2000, 200);
}

}  // namespace
}  // namespace fabloc

namespace fabloc {
namespace {

// A walked survey: two corridors 30 m long, one scan every 1.5 m by each of three walks (offset by
// 0.5 m), which DBSCAN with eps 1 m chains into one cluster per corridor. The split cuts them into
// cells no wider than the bound, each giving one environment scan, so places follow the survey.
TEST(TrainingSplitTest, WalkedCorridorsAreCutIntoBoundedCells) {
  std::vector<LabelledScan> scans;
  for (int corridor = 0; corridor < 2; ++corridor) {
    for (int walk = 0; walk < 3; ++walk) {
      for (double x = 0.5 * walk; x <= 30.0; x += 1.5) scans.push_back(ScanAt(x, 10.0 * corridor, 0, 0));
    }
  }
  SplitOptions paper;
  paper.max_cluster_extent_m = 0.0;
  EXPECT_EQ(SplitForTraining(scans, paper).num_clusters, 2) << "DBSCAN alone chains each corridor";

  SplitOptions options;  // the default bound, 2 m
  const TrainingSplit split = SplitForTraining(scans, options);
  EXPECT_GE(split.num_clusters, 2 * 14);
  ASSERT_EQ(split.environment.size(), static_cast<size_t>(split.num_clusters));
  std::map<int, std::pair<double, double>> x_range;  // cluster -> (min x, max x) over its places
  for (size_t p = 0; p < split.places.size(); ++p) {
    const double x = scans[split.places[p]].location.x;
    auto [it, fresh] = x_range.emplace(split.place_cluster[p], std::pair{x, x});
    it->second.first = std::min(it->second.first, x);
    it->second.second = std::max(it->second.second, x);
  }
  for (const auto& [cluster, range] : x_range) {
    EXPECT_LE(range.second - range.first, options.max_cluster_extent_m) << "cluster " << cluster;
  }
  // Every scan of a cell is its environment scan or a place: no scan is left out.
  std::set<size_t> used(split.places.begin(), split.places.end());
  used.insert(split.environment.begin(), split.environment.end());
  EXPECT_EQ(used.size(), scans.size());
}

// Surveys at reference points, whose clusters are within the bound, split exactly as DBSCAN alone
// (the paper's protocol, which top-1 reproduces the paper with).
TEST(TrainingSplitTest, NarrowClustersAreLeftAsDbscanFoundThem) {
  std::vector<LabelledScan> scans = SyntheticSite(6, 60);
  SplitOptions bounded;
  bounded.seed = 5;
  SplitOptions paper = bounded;
  paper.max_cluster_extent_m = 0.0;
  const TrainingSplit a = SplitForTraining(scans, bounded), b = SplitForTraining(scans, paper);
  EXPECT_EQ(a.environment, b.environment);
  EXPECT_EQ(a.places, b.places);
  EXPECT_EQ(a.place_cluster, b.place_cluster);
}

}  // namespace
}  // namespace fabloc
