// Tests for the weighted-kNN baseline on a synthetic site whose answers are known, against a dense
// brute-force statement of the method, for its pruned search of the k nearest against a full pass
// over every training scan (real UJIIndoorLoc scans, ties, scans sharing no access point), and for
// its error cases, and for its memory growing as the site does.
#include "core/knn.h"

#include "core/csv_dataset.h"
#include "core/knn_lanes.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace fabloc {
namespace {

using ::testing::HasSubstr;

// Two buildings x two floors, each with its own four access points at the corners of a 40 m
// square; scans on a 5 m grid hear them with RSSI falling 1 dB per metre.
std::vector<LabelledScan> SyntheticSite() {
  std::vector<LabelledScan> scans;
  for (int b = 0; b < 2; ++b) {
    for (int f = 0; f < 2; ++f) {
      for (int gx = 0; gx <= 8; ++gx) {
        for (int gy = 0; gy <= 8; ++gy) {
          LabelledScan s;
          s.location = Location{b, f, 1000.0 * b + 5.0 * gx, 4864000.0 + 5.0 * gy};
          for (int ap = 0; ap < 4; ++ap) {
            double ax = 1000.0 * b + 40.0 * (ap % 2), ay = 4864000.0 + 40.0 * (ap / 2);
            double d = std::hypot(s.location.x - ax, s.location.y - ay);
            s.readings.push_back(Reading{"b" + std::to_string(b) + "f" + std::to_string(f) + "ap" + std::to_string(ap),
                                         -30.0 - d});
          }
          scans.push_back(s);
        }
      }
    }
  }
  return scans;
}

// The method as knn.h states it, computed densely over every scan.
Location Reference(const std::vector<LabelledScan>& db, const std::vector<Reading>& query, const KnnOptions& o) {
  auto powed = [&](double r) {
    r = std::clamp(r, o.min_rssi_dbm, 0.0);
    return std::pow((r - o.min_rssi_dbm + 1.0) / (-o.min_rssi_dbm + 1.0), o.beta);
  };
  std::map<std::string, double> known;
  for (const LabelledScan& s : db) for (const Reading& r : s.readings) known[r.bssid] = 0.0;
  std::map<std::string, double> q = known;
  for (const Reading& r : query) if (q.count(r.bssid)) q[r.bssid] = powed(r.rssi_dbm);
  std::vector<std::pair<double, size_t>> dist;
  for (size_t i = 0; i < db.size(); ++i) {
    std::map<std::string, double> b = known;
    for (const Reading& r : db[i].readings) b[r.bssid] = static_cast<float>(powed(r.rssi_dbm));
    double num = 0.0, den = 0.0;
    for (const auto& [bssid, qv] : q) {
      num += std::abs(qv - b[bssid]);
      den += qv + b[bssid];
    }
    dist.emplace_back(num / den, i);
  }
  std::sort(dist.begin(), dist.end());
  dist.resize(std::min<size_t>(dist.size(), static_cast<size_t>(o.k)));
  auto vote = [&](auto label_of) {
    std::vector<std::pair<int, double>> totals;
    for (const auto& [d, i] : dist) {
      auto [ok, label] = label_of(i);
      if (!ok) continue;
      auto it = std::find_if(totals.begin(), totals.end(), [&](auto& t) { return t.first == label; });
      if (it == totals.end()) totals.emplace_back(label, 1.0 / (d + 1e-6)); else it->second += 1.0 / (d + 1e-6);
    }
    return std::max_element(totals.begin(), totals.end(), [](auto& a, auto& b) { return a.second < b.second; })->first;
  };
  Location out;
  out.building = vote([&](size_t i) { return std::make_pair(true, db[i].location.building); });
  out.floor = vote([&](size_t i) { return std::make_pair(db[i].location.building == out.building, db[i].location.floor); });
  double wx = 0, wy = 0, w = 0;
  for (const auto& [d, i] : dist) {
    if (db[i].location.building != out.building || db[i].location.floor != out.floor) continue;
    wx += db[i].location.x / (d + 1e-6) * 1.0;
    wy += db[i].location.y / (d + 1e-6) * 1.0;
    w += 1.0 / (d + 1e-6);
  }
  out.x = wx / w;
  out.y = wy / w;
  return out;
}

std::unique_ptr<KnnLocalizer> MustBuild(const std::vector<LabelledScan>& scans, const KnnOptions& options) {
  StatusOr<std::unique_ptr<KnnLocalizer>> knn = KnnLocalizer::Build(scans, options);
  EXPECT_TRUE(knn.ok()) << knn.status().ToString();
  return knn.ok() ? std::move(knn).value() : nullptr;
}

TEST(KnnTest, AnExactTrainingScanIsFoundWhereItWasTaken) {
  std::vector<LabelledScan> site = SyntheticSite();
  std::unique_ptr<KnnLocalizer> knn = MustBuild(site, KnnOptions{});
  ASSERT_NE(knn, nullptr);
  for (size_t i : {size_t{0}, size_t{40}, size_t{100}, size_t{200}, site.size() - 1}) {
    StatusOr<KnnAnswer> answer = knn->Localize(site[i].readings);
    ASSERT_TRUE(answer.ok()) << answer.status().ToString();
    EXPECT_EQ(answer->location.building, site[i].location.building);
    EXPECT_EQ(answer->location.floor, site[i].location.floor);
    // The exact match weighs 1e6; the rest together a few hundred at most.
    EXPECT_NEAR(answer->location.x, site[i].location.x, 0.01);
    EXPECT_NEAR(answer->location.y, site[i].location.y, 0.01);
    EXPECT_EQ(answer->unknown_bssids, 0);
  }
}

TEST(KnnTest, MatchesDenseReferenceOnNoisyQueries) {
  std::vector<LabelledScan> site = SyntheticSite();
  std::mt19937_64 rng(11);
  for (int k : {1, 3, 11, 1000}) {
    KnnOptions options;
    options.k = k;
    std::unique_ptr<KnnLocalizer> knn = MustBuild(site, options);
    ASSERT_NE(knn, nullptr);
    for (int trial = 0; trial < 20; ++trial) {
      SCOPED_TRACE("k " + std::to_string(k) + " trial " + std::to_string(trial));
      // A scan near a training scan, with noise, a dropped reading and a reading of another floor.
      const LabelledScan& base = site[rng() % site.size()];
      std::vector<Reading> query;
      for (const Reading& r : base.readings) {
        if (rng() % 4 == 0) continue;
        query.push_back(Reading{r.bssid, r.rssi_dbm + std::normal_distribution<double>(0, 4)(rng)});
      }
      const LabelledScan& other = site[rng() % site.size()];
      if (other.location.floor != base.location.floor || other.location.building != base.location.building) {
        query.push_back(Reading{other.readings[0].bssid, -95.0});
      }
      if (query.empty()) query.push_back(base.readings[0]);
      StatusOr<KnnAnswer> answer = knn->Localize(query);
      ASSERT_TRUE(answer.ok()) << answer.status().ToString();
      Location expected = Reference(site, query, options);
      EXPECT_EQ(answer->location.building, expected.building);
      EXPECT_EQ(answer->location.floor, expected.floor);
      EXPECT_NEAR(answer->location.x, expected.x, 1e-3);
      EXPECT_NEAR(answer->location.y, expected.y, 1e-3);
    }
  }
}

TEST(KnnTest, PositionIsTheInverseDistanceWeightedMean) {
  // Two database scans; the query halves the powed value of A's access point, so with k = 2 the
  // answer lies between them, nearer A. Distances are computed here from the header's formulas.
  KnnOptions options;
  options.k = 2;
  std::vector<LabelledScan> db(2);
  db[0].location = Location{0, 0, 0.0, 0.0};
  db[0].readings = {{"A", -40.0}};
  db[1].location = Location{0, 0, 10.0, 20.0};
  db[1].readings = {{"A", -40.0}, {"B", -40.0}};
  std::unique_ptr<KnnLocalizer> knn = MustBuild(db, options);
  ASSERT_NE(knn, nullptr);
  auto powed = [&](double r) { return std::pow((r + 105.0) / 105.0, options.beta); };
  double a = static_cast<float>(powed(-40.0));
  double q = powed(-60.0);
  double d0 = std::abs(q - a) / (q + a);
  double d1 = (std::abs(q - a) + a) / (q + 2 * a);
  double w0 = 1 / (d0 + 1e-6), w1 = 1 / (d1 + 1e-6);
  StatusOr<KnnAnswer> answer = knn->Localize({{"A", -60.0}});
  ASSERT_TRUE(answer.ok()) << answer.status().ToString();
  EXPECT_NEAR(answer->location.x, 10.0 * w1 / (w0 + w1), 1e-6);
  EXPECT_NEAR(answer->location.y, 20.0 * w1 / (w0 + w1), 1e-6);
  EXPECT_LT(answer->location.x, 5.0);
}

TEST(KnnTest, BuildingVoteOutweighsTheSingleNearestScan) {
  // The nearest scan is in building 0, but the next three (in building 1, each a little farther
  // because of access point C) weigh more together.
  std::vector<LabelledScan> db(4);
  db[0].location = Location{0, 0, 0.0, 0.0};
  db[0].readings = {{"A", -50.0}, {"B", -70.0}};
  for (int i = 1; i < 4; ++i) {
    db[i].location = Location{1, 2, 100.0 + i, 0.0};
    db[i].readings = {{"A", -52.0}, {"B", -68.0}, {"C", -90.0}};
  }
  KnnOptions options;
  options.k = 4;
  std::unique_ptr<KnnLocalizer> knn = MustBuild(db, options);
  ASSERT_NE(knn, nullptr);
  std::vector<Reading> query = {{"A", -51.0}, {"B", -69.0}};
  StatusOr<KnnAnswer> answer = knn->Localize(query);
  ASSERT_TRUE(answer.ok());
  EXPECT_EQ(answer->location.building, 1);
  EXPECT_EQ(answer->location.floor, 2);
  EXPECT_NEAR(answer->location.x, 102.0, 1e-6);
  options.k = 1;
  knn = MustBuild(db, options);
  answer = knn->Localize(query);
  ASSERT_TRUE(answer.ok());
  EXPECT_EQ(answer->location.building, 0);
}

TEST(KnnTest, UnknownBssidsAreCountedAndIgnored) {
  std::vector<LabelledScan> site = SyntheticSite();
  std::unique_ptr<KnnLocalizer> knn = MustBuild(site, KnnOptions{});
  ASSERT_NE(knn, nullptr);
  std::vector<Reading> query = site[50].readings;
  StatusOr<KnnAnswer> plain = knn->Localize(query);
  query.push_back({"never-seen-1", -40.0});
  query.insert(query.begin(), Reading{"never-seen-2", -80.0});
  StatusOr<KnnAnswer> with_unknown = knn->Localize(query);
  ASSERT_TRUE(plain.ok() && with_unknown.ok());
  EXPECT_EQ(with_unknown->unknown_bssids, 2);
  EXPECT_EQ(with_unknown->location.x, plain->location.x);
  EXPECT_EQ(with_unknown->location.y, plain->location.y);
}

TEST(KnnTest, ReadingsWeakerThanTheFloorClampToIt) {
  std::vector<LabelledScan> site = SyntheticSite();
  std::unique_ptr<KnnLocalizer> knn = MustBuild(site, KnnOptions{});
  ASSERT_NE(knn, nullptr);
  std::vector<Reading> a = {{"b1f0ap0", -60.0}, {"b1f0ap1", -104.0}};
  std::vector<Reading> b = {{"b1f0ap0", -60.0}, {"b1f0ap1", -130.0}};
  StatusOr<KnnAnswer> ra = knn->Localize(a), rb = knn->Localize(b);
  ASSERT_TRUE(ra.ok() && rb.ok());
  EXPECT_EQ(ra->location.x, rb->location.x);
  EXPECT_EQ(ra->location.y, rb->location.y);
}

TEST(KnnTest, KLargerThanTheDatabaseUsesEveryScan) {
  std::vector<LabelledScan> db(2);
  db[0].location = Location{0, 0, 0.0, 0.0};
  db[0].readings = {{"A", -40.0}};
  db[1].location = Location{0, 0, 4.0, 0.0};
  db[1].readings = {{"B", -40.0}};
  KnnOptions options;
  options.k = 50;
  std::unique_ptr<KnnLocalizer> knn = MustBuild(db, options);
  ASSERT_NE(knn, nullptr);
  StatusOr<KnnAnswer> answer = knn->Localize({{"A", -40.0}});
  ASSERT_TRUE(answer.ok());
  // Scan 1 shares nothing with the query (distance 1) but still counts with weight ~1.
  EXPECT_GT(answer->location.x, 0.0);
  EXPECT_LT(answer->location.x, 1e-4);
}

TEST(KnnTest, RejectsBadQueriesNamingTheBssid) {
  std::vector<LabelledScan> site = SyntheticSite();
  std::unique_ptr<KnnLocalizer> knn = MustBuild(site, KnnOptions{});
  ASSERT_NE(knn, nullptr);
  StatusOr<KnnAnswer> nan = knn->Localize({{"b0f0ap0", -50.0}, {"b0f0ap1", std::nan("")}});
  ASSERT_FALSE(nan.ok());
  EXPECT_EQ(nan.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(nan.status().message(), HasSubstr("b0f0ap1"));
  StatusOr<KnnAnswer> inf = knn->Localize({{"zz", std::numeric_limits<double>::infinity()}, {"b0f0ap1", -50.0}});
  ASSERT_FALSE(inf.ok());
  EXPECT_THAT(inf.status().message(), HasSubstr("zz"));
  StatusOr<KnnAnswer> dup = knn->Localize({{"b0f0ap0", -50.0}, {"b0f0ap1", -60.0}, {"b0f0ap0", -55.0}});
  ASSERT_FALSE(dup.ok());
  EXPECT_EQ(dup.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(dup.status().message(), HasSubstr("b0f0ap0"));
  StatusOr<KnnAnswer> unknown = knn->Localize({{"nope", -50.0}});
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(unknown.status().message(), HasSubstr("known"));
  StatusOr<KnnAnswer> empty = knn->Localize({});
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.status().code(), StatusCode::kInvalidArgument);
}

// The k nearest by a full pass over every training scan: Sorensen distances over the union of
// access points, sorted by (distance, index), those sharing nothing at distance 1 included.
class FullPass {
 public:
  FullPass(const std::vector<LabelledScan>& db, const KnnOptions& o) : options_(o) {
    for (const LabelledScan& s : db) {
      scans_.emplace_back();
      for (const Reading& r : s.readings) {
        auto [it, added] = index_.emplace(r.bssid, static_cast<int>(index_.size()));
        scans_.back().emplace_back(it->second, static_cast<float>(Powed(r.rssi_dbm)));
      }
    }
  }
  double Powed(double r) const { return PowedRssi(r, options_.min_rssi_dbm, options_.beta); }

  std::vector<double> distances;  // per training scan, of the last query
  std::vector<uint32_t> Nearest(const std::vector<Reading>& query) {
    std::vector<double> q(index_.size(), 0.0);
    double query_sum = 0.0;
    for (const Reading& r : query) {
      auto it = index_.find(r.bssid);
      if (it == index_.end()) continue;
      q[static_cast<size_t>(it->second)] = Powed(r.rssi_dbm);
      query_sum += q[static_cast<size_t>(it->second)];
    }
    distances.clear();
    std::vector<std::pair<double, uint32_t>> order;
    for (uint32_t i = 0; i < scans_.size(); ++i) {
      double scan_sum = 0.0, differences = query_sum;
      for (const auto& [ap, b] : scans_[i]) {
        const double qv = q[static_cast<size_t>(ap)];
        scan_sum += b;
        differences += qv > 0.0 ? std::abs(qv - b) - qv : b;
      }
      distances.push_back(differences / (query_sum + scan_sum));
      order.emplace_back(distances.back(), i);
    }
    std::sort(order.begin(), order.end());
    std::vector<uint32_t> nearest;
    for (size_t i = 0; i < std::min<size_t>(order.size(), static_cast<size_t>(options_.k)); ++i) {
      nearest.push_back(order[i].second);
    }
    return nearest;
  }

 private:
  KnnOptions options_;
  std::unordered_map<std::string, int> index_;
  std::vector<std::vector<std::pair<int, float>>> scans_;
};

// Holds `knn`'s neighbours of `query` to the full pass: the same scans in the same order, but for
// scans whose distances differ by rounding only (summed in another order), the same distances and
// weights. Returns how many neighbours tie exactly with the next in the full pass.
int ExpectNeighboursOfFullPass(const KnnLocalizer& knn, FullPass& full_pass, const std::vector<Reading>& query) {
  struct {
    std::vector<uint32_t> nearest;
    std::vector<double> distances;
  } full;
  full.nearest = full_pass.Nearest(query);
  full.distances = full_pass.distances;
  StatusOr<std::vector<KnnNeighbour>> fast = knn.Neighbours(query);
  EXPECT_TRUE(fast.ok()) << fast.status().ToString();
  if (!fast.ok()) return 0;
  EXPECT_EQ(fast->size(), full.nearest.size());
  int ties = 0;
  for (size_t i = 0; i < std::min(fast->size(), full.nearest.size()); ++i) {
    const KnnNeighbour& got = (*fast)[i];
    const double want = full.distances[full.nearest[i]];
    if (got.scan != full.nearest[i]) {
      EXPECT_NEAR(full.distances[got.scan], want, 1e-12) << "neighbour " << i << ": scan " << got.scan
                                                         << " instead of scan " << full.nearest[i];
    }
    EXPECT_NEAR(got.distance, want, 1e-12) << "neighbour " << i;
    // d(1 / (d + 1e-6)) = -w^2 dd: near distance 0 the weight magnifies rounding by up to 1e12.
    EXPECT_NEAR(got.weight, 1.0 / (want + 1e-6), got.weight * got.weight * 1e-14 + 1e-12 * got.weight)
        << "neighbour " << i;
    if (i + 1 < full.nearest.size() && full.distances[full.nearest[i + 1]] == want) ++ties;
  }
  return ties;
}

TEST(KnnTest, PrunedSearchFindsTheNearestOfAFullPassOnUjiIndoorLoc) {
  StatusOr<std::vector<LabelledScan>> all = LoadUjiCsvFile(FABLOC_SOURCE_DIR "/data/ujiindoorloc-training.csv.gz");
  ASSERT_TRUE(all.ok()) << all.status().ToString();
  const std::vector<LabelledScan>& db = *all;
  for (int k : {1, 11, 40}) {  // k = 1 meets no tie inside the k nearest
    KnnOptions options;
    options.k = k;
    std::unique_ptr<KnnLocalizer> knn = MustBuild(db, options);
    ASSERT_NE(knn, nullptr);
    FullPass full_pass(db, options);
    std::mt19937 rng(static_cast<uint32_t>(k));
    std::uniform_int_distribution<int> shift(-4, 4);
    int ties = 0, queries = 0;
    for (size_t i = 0; i < db.size(); i += 307) {
      if (db[i].readings.empty()) continue;
      // A training scan as it was (it ties with its duplicates), moved a few dB, and with its
      // strongest reading missing (the search then starts from another access point).
      std::vector<Reading> moved = db[i].readings, thinned = db[i].readings;
      for (Reading& r : moved) r.rssi_dbm += shift(rng);
      thinned.erase(std::max_element(thinned.begin(), thinned.end(),
                                     [](const Reading& a, const Reading& b) { return a.rssi_dbm < b.rssi_dbm; }));
      std::vector<Reading> as_taken = db[i].readings;
      for (const std::vector<Reading>* query : {&as_taken, &moved, &thinned}) {
        if (query->empty()) continue;
        ties += ExpectNeighboursOfFullPass(*knn, full_pass, *query);
        ++queries;
      }
    }
    EXPECT_GT(queries, 150);
    if (k > 1) {
      EXPECT_GT(ties, 0) << "k " << k << ": no exact tie met; the test no longer covers ties";
    }
  }
}

TEST(KnnTest, ScansSharingNoAccessPointCompleteTheKAtDistanceOne) {
  std::vector<LabelledScan> site = SyntheticSite();
  KnnOptions options;
  options.k = 11;
  // Three scans hear an access point no other scan hears; a query hearing only it has three
  // neighbours below distance 1, then the first scans of the site (in order) at distance 1.
  for (size_t i : {300u, 17u, 200u}) site[i].readings.push_back({"rare", -50.0 - static_cast<double>(i % 7)});
  std::unique_ptr<KnnLocalizer> knn = MustBuild(site, options);
  ASSERT_NE(knn, nullptr);
  const std::vector<Reading> query = {{"rare", -52.0}};
  FullPass full_pass(site, options);
  ExpectNeighboursOfFullPass(*knn, full_pass, query);
  StatusOr<std::vector<KnnNeighbour>> nearest = knn->Neighbours(query);
  ASSERT_TRUE(nearest.ok());
  ASSERT_EQ(nearest->size(), 11u);
  for (size_t i = 0; i < 3; ++i) EXPECT_LT((*nearest)[i].distance, 1.0);
  std::vector<uint32_t> sharing = {(*nearest)[0].scan, (*nearest)[1].scan, (*nearest)[2].scan};
  std::sort(sharing.begin(), sharing.end());
  EXPECT_EQ(sharing, (std::vector<uint32_t>{17, 200, 300}));
  uint32_t expected = 0;
  for (size_t i = 3; i < nearest->size(); ++i, ++expected) {
    if (expected == 17) ++expected;
    EXPECT_EQ((*nearest)[i].scan, expected);
    EXPECT_EQ((*nearest)[i].distance, 1.0);
  }
  // Identical training scans tie; the lower index comes first.
  std::vector<LabelledScan> twins = SyntheticSite();
  twins.push_back(twins[40]);
  twins.insert(twins.begin(), twins[40]);
  std::unique_ptr<KnnLocalizer> with_twins = MustBuild(twins, options);
  ASSERT_NE(with_twins, nullptr);
  std::vector<Reading> near_40 = twins[0].readings;
  for (Reading& r : near_40) r.rssi_dbm -= 1.0;
  FullPass twins_full_pass(twins, options);
  EXPECT_GT(ExpectNeighboursOfFullPass(*with_twins, twins_full_pass, near_40), 0);
}

// LocalizeAtBestShift as knn.h states it: Localize on a shifted copy of the readings per shift,
// keeping the first answer of least mean distance; shifts whose copy Localize refuses are skipped.
StatusOr<KnnAnswer> BestOfLocalizeAtEachShift(const KnnLocalizer& knn, const std::vector<Reading>& readings,
                                              const std::vector<double>& shifts) {
  StatusOr<KnnAnswer> best = Status::InvalidArgument("no shift tried");
  std::vector<Reading> shifted = readings;
  for (size_t j = 0; j < shifts.size(); ++j) {
    for (size_t i = 0; i < readings.size(); ++i) shifted[i].rssi_dbm = readings[i].rssi_dbm + shifts[j];
    StatusOr<KnnAnswer> answer = knn.Localize(shifted);
    if (j == 0 && !answer.ok()) return answer;
    if (answer.ok() && (!best.ok() || answer->mean_distance < best->mean_distance)) best = std::move(answer);
  }
  return best;
}

// Every field of the one-search answer equals the per-shift answer's, bit for bit.
void ExpectSameAnswer(const StatusOr<KnnAnswer>& got, const StatusOr<KnnAnswer>& want, const std::string& what) {
  ASSERT_EQ(got.ok(), want.ok()) << what << ": " << got.status().ToString() << " / " << want.status().ToString();
  if (!got.ok()) {
    EXPECT_EQ(got.status().message(), want.status().message()) << what;
    return;
  }
  EXPECT_EQ(got->location.building, want->location.building) << what;
  EXPECT_EQ(got->location.floor, want->location.floor) << what;
  EXPECT_EQ(got->location.x, want->location.x) << what;
  EXPECT_EQ(got->location.y, want->location.y) << what;
  EXPECT_EQ(got->unknown_bssids, want->unknown_bssids) << what;
  EXPECT_EQ(got->floor_votes, want->floor_votes) << what;
  EXPECT_EQ(got->mean_distance, want->mean_distance) << what;
}

// Scans whose distances to the query lie a float rounding apart or less (one reading moved by a
// few millionths of a dB, so that its powed value moves by about an ulp of a float), and twins,
// spread over several blocks of the search among scans that share nothing with them: the float
// lanes cannot order them, the exact scores must, ties to the lower index.
TEST(KnnTest, NearTiesBelowTheFloatRoundingAreOrderedAsByAFullPass) {
  std::vector<LabelledScan> site;
  std::mt19937 rng(17);
  std::uniform_int_distribution<int> filler_rssi(-100, -30);
  for (int i = 0; i < 7000; ++i) {
    LabelledScan filler;
    filler.location = Location{1, i % 3, static_cast<double>(i % 100), static_cast<double>(i / 100)};
    for (int ap = 0; ap < 6; ++ap) filler.readings.push_back({"f" + std::to_string((i + ap) % 40), static_cast<double>(filler_rssi(rng))});
    site.push_back(filler);
  }
  for (int i = 0; i < 40; ++i) {
    LabelledScan near;
    near.location = Location{0, i % 2, static_cast<double>(i), 0.0};
    for (int ap = 0; ap < 10; ++ap) {
      const double moved = ap == 0 ? 4e-6 * static_cast<double>(i % 20) : 0.0;
      near.readings.push_back({"n" + std::to_string(ap), -50.0 - 3.0 * ap + moved});
    }
    site[static_cast<size_t>(i) * 173 + 11] = near;  // i and i + 20 are twins, blocks apart
  }
  for (int k : {1, 11, 30}) {
    KnnOptions options;
    options.k = k;
    std::unique_ptr<KnnLocalizer> knn = MustBuild(site, options);
    ASSERT_NE(knn, nullptr);
    FullPass full_pass(site, options);
    for (double loudness : {-40.0, -52.0, -60.0}) {
      std::vector<Reading> query;
      for (int ap = 0; ap < 10; ++ap) query.push_back({"n" + std::to_string(ap), loudness - 2.0 * ap});
      query.push_back({"f3", -70.0});
      SCOPED_TRACE("k " + std::to_string(k) + " query at " + std::to_string(loudness));
      const int ties = ExpectNeighboursOfFullPass(*knn, full_pass, query);
      if (k > 1) {
        EXPECT_GT(ties, 0);
      }
      StatusOr<std::vector<KnnNeighbour>> nearest = knn->Neighbours(query);
      ASSERT_TRUE(nearest.ok());
      for (size_t i = 0; i + 1 < nearest->size(); ++i) {
        const KnnNeighbour& a = (*nearest)[i];
        const KnnNeighbour& b = (*nearest)[i + 1];
        EXPECT_TRUE(a.distance < b.distance || (a.distance == b.distance && a.scan < b.scan)) << "neighbour " << i;
      }
      const std::vector<double> shifts = {0.0, 1e-6, -1e-6, 2e-6, -3.0};
      ExpectSameAnswer(knn->LocalizeAtBestShift(query, shifts), BestOfLocalizeAtEachShift(*knn, query, shifts),
                       "shifts a millionth of a dB apart");
    }
  }
}

// The scalar kernel of the lanes (knn_lanes.h) and the AVX2 one give the same answers.
TEST(KnnTest, TheScalarAndTheVectorLanesGiveTheSameAnswers) {
  StatusOr<std::vector<LabelledScan>> all = LoadUjiCsvFile(FABLOC_SOURCE_DIR "/data/ujiindoorloc-training.csv.gz");
  ASSERT_TRUE(all.ok()) << all.status().ToString();
  std::vector<LabelledScan> train, held_out;
  for (size_t i = 0; i < all->size(); ++i) (i % 211 == 0 ? held_out : train).push_back((*all)[i]);
  std::unique_ptr<KnnLocalizer> knn = MustBuild(train, KnnOptions{});
  ASSERT_NE(knn, nullptr);
  const std::vector<double> shifts = {0.0, -8.0, -4.0, 4.0, 8.0};
  struct Answers {
    std::vector<StatusOr<KnnAnswer>> best;
    std::vector<std::vector<KnnNeighbour>> neighbours;
  };
  auto answer_all = [&](KnnLaneKernel kernel) {
    UseKnnLaneKernel(kernel);
    Answers out;
    for (const LabelledScan& scan : held_out) {
      out.best.push_back(knn->LocalizeAtBestShift(scan.readings, shifts));
      StatusOr<std::vector<KnnNeighbour>> nearest = knn->Neighbours(scan.readings);
      out.neighbours.push_back(nearest.ok() ? *nearest : std::vector<KnnNeighbour>{});
    }
    UseKnnLaneKernel(KnnLaneKernel::kBest);
    return out;
  };
  const Answers vector_lanes = answer_all(KnnLaneKernel::kBest);
  const Answers scalar_lanes = answer_all(KnnLaneKernel::kScalar);
  ASSERT_GT(held_out.size(), 50u);
  for (size_t q = 0; q < held_out.size(); ++q) {
    ExpectSameAnswer(scalar_lanes.best[q], vector_lanes.best[q], "scan " + std::to_string(q));
    ASSERT_EQ(scalar_lanes.neighbours[q].size(), vector_lanes.neighbours[q].size());
    for (size_t i = 0; i < scalar_lanes.neighbours[q].size(); ++i) {
      EXPECT_EQ(scalar_lanes.neighbours[q][i].scan, vector_lanes.neighbours[q][i].scan);
      EXPECT_EQ(scalar_lanes.neighbours[q][i].distance, vector_lanes.neighbours[q][i].distance);
    }
  }
}

// A site's answer at one shift comes from the one-shift search (one float per scan, knn_lanes.h);
// the same shift repeated goes through the all-shifts search (eight lanes a scan), whose first
// copy wins the tie: the two give the same answer bit for bit, with either kernel.
TEST(KnnTest, TheOneShiftSearchAgreesWithTheAllShiftsSearchAtTheSameShift) {
  StatusOr<std::vector<LabelledScan>> all = LoadUjiCsvFile(FABLOC_SOURCE_DIR "/data/ujiindoorloc-training.csv.gz");
  ASSERT_TRUE(all.ok()) << all.status().ToString();
  std::vector<LabelledScan> train, held_out;
  for (size_t i = 0; i < all->size(); ++i) (i % 173 == 0 ? held_out : train).push_back((*all)[i]);
  ASSERT_GT(held_out.size(), 50u);
  for (int k : {1, 11}) {
    KnnOptions options;
    options.k = k;
    std::unique_ptr<KnnLocalizer> knn = MustBuild(train, options);
    ASSERT_NE(knn, nullptr);
    for (KnnLaneKernel kernel : {KnnLaneKernel::kBest, KnnLaneKernel::kScalar}) {
      UseKnnLaneKernel(kernel);
      for (double shift : {0.0, -6.0, 7.5}) {
        const std::vector<double> one = {shift}, twice = {shift, shift}, eight(KnnLocalizer::kMaxShifts, shift);
        for (size_t q = 0; q < held_out.size(); ++q) {
          const std::string what = "k " + std::to_string(k) + " shift " + std::to_string(shift) + " scan " + std::to_string(q);
          const StatusOr<KnnAnswer> alone = knn->LocalizeAtBestShift(held_out[q].readings, one);
          ExpectSameAnswer(knn->LocalizeAtBestShift(held_out[q].readings, twice), alone, what);
          ExpectSameAnswer(knn->LocalizeAtBestShift(held_out[q].readings, eight), alone, what);
        }
      }
    }
    UseKnnLaneKernel(KnnLaneKernel::kBest);
  }
}

// The gain search's shifts at range r, and lists of other lengths (1 to kMaxShifts) and orders: one
// whose first shift is far from the best, and one of shifts so close that the best wins by a hair
// (mean distances a few ulps to 1e-6 apart, far below the float lanes' rounding: the exact scores
// must decide).
std::vector<std::vector<double>> ShiftLists() {
  return {{0.0, -10.0, -5.0, 5.0, 10.0},
          {0.0},
          {-7.5},
          {0.0, -4.0, -2.0, 2.0, 4.0},
          {0.0, 6.0},
          {3.0, -7.0, 0.0, 12.5, -1.5, 20.0, -20.0, 9.0},
          {25.0, -3.0, 0.0, 3.0},
          {0.0, 1e-9, -1e-9, 1e-6, -1e-6, 1e-3, -1e-3}};
}

TEST(KnnTest, BestShiftIsTheBestOfLocalizeAtEachShiftOnUjiIndoorLoc) {
  StatusOr<std::vector<LabelledScan>> all = LoadUjiCsvFile(FABLOC_SOURCE_DIR "/data/ujiindoorloc-training.csv.gz");
  ASSERT_TRUE(all.ok()) << all.status().ToString();
  // Held out: every 97th scan; the localizer knows the others.
  std::vector<LabelledScan> train, held_out;
  for (size_t i = 0; i < all->size(); ++i) (i % 97 == 0 ? held_out : train).push_back((*all)[i]);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> jitter(-4.0, 4.0);
  std::uniform_int_distribution<int> gain(-12, 12);
  for (int k : {1, 11}) {
    KnnOptions options;
    options.k = k;
    std::unique_ptr<KnnLocalizer> knn = MustBuild(train, options);
    ASSERT_NE(knn, nullptr);
    int differing_shifts = 0;
    for (size_t q = 0; q < held_out.size(); ++q) {
      // The scan as taken, and jittered and shifted as another phone would read it.
      std::vector<Reading> phone = held_out[q].readings;
      const int offset = gain(rng);
      for (Reading& r : phone) r.rssi_dbm += jitter(rng) + offset;
      for (const std::vector<Reading>* query : {&held_out[q].readings, &phone}) {
        for (const std::vector<double>& shifts : ShiftLists()) {
          const StatusOr<KnnAnswer> want = BestOfLocalizeAtEachShift(*knn, *query, shifts);
          ExpectSameAnswer(knn->LocalizeAtBestShift(*query, shifts), want,
                           "k " + std::to_string(k) + " scan " + std::to_string(q));
          differing_shifts += want.ok() && want->mean_distance < knn->Localize(*query)->mean_distance;
        }
      }
    }
    // The shifts matter: many answers come from another shift than the first.
    EXPECT_GT(differing_shifts, 100) << "k " << k;
  }
}

TEST(KnnTest, BestShiftIsTheBestOfLocalizeAtEachShiftOnRandomSites) {
  for (uint32_t seed = 1; seed <= 30; ++seed) {
    std::mt19937 rng(seed);
    const int aps = std::uniform_int_distribution<int>(2, 40)(rng);
    const int scans = std::uniform_int_distribution<int>(1, 300)(rng);
    std::uniform_int_distribution<int> ap_of(0, aps - 1), heard(1, 8), floor(0, 2);
    // RSSI beyond both ends of the representation (clamped) and on whole dB (ties).
    std::uniform_int_distribution<int> rssi(-115, 5);
    std::uniform_real_distribution<double> where(0.0, 100.0);
    auto random_readings = [&](int count) {
      std::vector<Reading> readings;
      std::vector<bool> used(static_cast<size_t>(aps), false);
      for (int i = 0; i < count; ++i) {
        const int ap = ap_of(rng);
        if (used[static_cast<size_t>(ap)]) continue;
        used[static_cast<size_t>(ap)] = true;
        readings.push_back({"ap" + std::to_string(ap), static_cast<double>(rssi(rng))});
      }
      return readings;
    };
    std::vector<LabelledScan> site;
    for (int s = 0; s < scans; ++s) {
      LabelledScan scan;
      scan.location = Location{floor(rng) % 2, floor(rng), where(rng), where(rng)};
      scan.readings = random_readings(heard(rng));
      site.push_back(scan);
      if (s % 10 == 3) site.push_back(scan);  // a twin: exact ties
    }
    KnnOptions options;
    options.k = std::uniform_int_distribution<int>(1, 20)(rng);
    std::unique_ptr<KnnLocalizer> knn = MustBuild(site, options);
    ASSERT_NE(knn, nullptr);
    for (int q = 0; q < 40; ++q) {
      std::vector<Reading> query = random_readings(heard(rng));
      if (q % 5 == 0) query.push_back({"never-surveyed", -60.0});
      for (const std::vector<double>& shifts : ShiftLists()) {
        ExpectSameAnswer(knn->LocalizeAtBestShift(query, shifts), BestOfLocalizeAtEachShift(*knn, query, shifts),
                         "seed " + std::to_string(seed) + " query " + std::to_string(q));
      }
    }
  }
}

// Shifts that tie, each with other neighbours: the first of them in the given order wins, whether
// the tie is with the first shift (searched to its end) or between later ones (cut at a ceiling).
TEST(KnnTest, BestShiftTiesGoToTheFirstShiftInOrder) {
  // Two places, each surveyed twice alike, on one access point heard 10 dB apart; a third far off.
  std::vector<LabelledScan> site;
  for (double rssi : {-50.0, -50.0, -60.0, -60.0, -90.0}) {
    LabelledScan scan;
    scan.location = Location{0, rssi == -50.0 ? 1 : rssi == -60.0 ? 2 : 3, -rssi, 2.0 * -rssi};
    scan.readings = {{"ap", rssi}};
    site.push_back(scan);
  }
  // Powed values (r + 128) / 128, exact in floats: a scan read as surveyed is at distance exactly 0.
  KnnOptions options;
  options.k = 2;
  options.min_rssi_dbm = -127.0;
  options.beta = 1.0;
  std::unique_ptr<KnnLocalizer> knn = MustBuild(site, options);
  ASSERT_NE(knn, nullptr);
  // Read at -55 dBm: +5 dB is the place at -50 exactly, -5 dB the one at -60 (both at distance 0).
  const std::vector<Reading> query = {{"ap", -55.0}};
  struct Case {
    std::vector<double> shifts;
    int32_t floor;  // the place the first of the tied shifts is
  };
  for (const Case& c : std::vector<Case>{{{5.0, -5.0}, 1},
                                         {{-5.0, 5.0}, 2},
                                         {{0.0, 5.0, -5.0}, 1},
                                         {{0.0, -5.0, 5.0}, 2},
                                         {{1.0, -5.0, 2.0, 5.0}, 2},
                                         {{-20.0, 5.0, 0.0, -5.0}, 1}}) {
    std::string what = "shifts";
    for (double shift : c.shifts) what += " " + std::to_string(shift);
    const StatusOr<KnnAnswer> got = knn->LocalizeAtBestShift(query, c.shifts);
    ASSERT_TRUE(got.ok()) << what << ": " << got.status().ToString();
    EXPECT_EQ(got->mean_distance, 0.0) << what;
    EXPECT_EQ(got->location.floor, c.floor) << what;
    ExpectSameAnswer(got, BestOfLocalizeAtEachShift(*knn, query, c.shifts), what);
  }
}

TEST(KnnTest, BestShiftRefusesWhatLocalizeRefusesAndSkipsShiftsThatOverflow) {
  std::unique_ptr<KnnLocalizer> knn = MustBuild(SyntheticSite(), KnnOptions{});
  ASSERT_NE(knn, nullptr);
  const std::vector<double> shifts = {0.0, -5.0, 5.0};
  for (const std::vector<Reading>& bad : std::vector<std::vector<Reading>>{
           {{"b0f0ap0", std::numeric_limits<double>::quiet_NaN()}},
           {{"b0f0ap0", -50.0}, {"b0f0ap0", -60.0}},
           {{"nowhere", -50.0}}}) {
    StatusOr<KnnAnswer> answer = knn->LocalizeAtBestShift(bad, shifts);
    EXPECT_EQ(answer.status().code(), StatusCode::kInvalidArgument);
    EXPECT_EQ(answer.status().message(), knn->Localize(bad).status().message());
  }
  // A reading at the largest double stays finite shifted down, not shifted up.
  const std::vector<Reading> huge = {{"b0f0ap0", std::numeric_limits<double>::max()}, {"b0f0ap1", -70.0}};
  const std::vector<double> overflowing = {0.0, -3.0, std::numeric_limits<double>::max()};
  ExpectSameAnswer(knn->LocalizeAtBestShift(huge, overflowing), BestOfLocalizeAtEachShift(*knn, huge, overflowing),
                   "largest double");
  EXPECT_EQ(knn->LocalizeAtBestShift({{"b0f0ap0", -50.0}}, std::vector<double>{}).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(knn->LocalizeAtBestShift({{"b0f0ap0", -50.0}}, std::vector<double>(KnnLocalizer::kMaxShifts + 1, 0.0))
                .status()
                .code(),
            StatusCode::kInvalidArgument);
}

TEST(KnnTest, RejectsBadDatabasesAndOptions) {
  EXPECT_EQ(KnnLocalizer::Build({}, KnnOptions{}).status().code(), StatusCode::kInvalidArgument);
  std::vector<LabelledScan> site = SyntheticSite();
  KnnOptions zero_k;
  zero_k.k = 0;
  EXPECT_EQ(KnnLocalizer::Build(site, zero_k).status().code(), StatusCode::kInvalidArgument);
  KnnOptions bad_floor;
  bad_floor.min_rssi_dbm = 5.0;
  EXPECT_EQ(KnnLocalizer::Build(site, bad_floor).status().code(), StatusCode::kInvalidArgument);
  site[7].readings.push_back(site[7].readings[0]);
  StatusOr<std::unique_ptr<KnnLocalizer>> dup = KnnLocalizer::Build(site, KnnOptions{});
  ASSERT_FALSE(dup.ok());
  EXPECT_THAT(dup.status().message(), HasSubstr("training scan 7"));
  EXPECT_THAT(dup.status().message(), HasSubstr(site[7].readings[0].bssid));
}

// `copies` copies of a campus of 520 small areas, each with its own four access points heard by its
// eight scans (random RSSI); each copy has its own access points and buildings, so the copies share
// nothing, and a campus spans 3 of the search's blocks of scans.
std::vector<LabelledScan> DisjointCampuses(int copies) {
  std::mt19937 rng(17);
  std::uniform_int_distribution<int> rssi(-95, -35);
  std::vector<LabelledScan> scans;
  for (int c = 0; c < copies; ++c) {
    for (int area = 0; area < 520; ++area) {
      for (int s = 0; s < 8; ++s) {
        LabelledScan scan;
        scan.location = Location{c * 520 + area, 0, 10.0 * s, 0.0};
        for (int ap = 0; ap < 4; ++ap) {
          scan.readings.push_back(Reading{
              "c" + std::to_string(c) + "a" + std::to_string(area) + "ap" + std::to_string(ap), static_cast<double>(rssi(rng))});
        }
        scans.push_back(std::move(scan));
      }
    }
  }
  return scans;
}

// The index keeps, per access point, only the blocks of scans that heard it: eight disjoint copies
// of a site take eight times the memory of one (a table of every access point x every block took
// 10.7 times), and a scan of the last copy still finds itself.
TEST(KnnTest, MemoryGrowsAsTheSiteDoes) {
  const std::unique_ptr<KnnLocalizer> one = MustBuild(DisjointCampuses(1), KnnOptions{});
  const std::vector<LabelledScan> eight_copies = DisjointCampuses(8);
  const std::unique_ptr<KnnLocalizer> eight = MustBuild(eight_copies, KnnOptions{});
  ASSERT_NE(one, nullptr);
  ASSERT_NE(eight, nullptr);
  const double ratio = static_cast<double>(eight->MemoryBytes()) / static_cast<double>(one->MemoryBytes());
  EXPECT_GT(ratio, 7.5);
  EXPECT_LT(ratio, 8.4);
  const LabelledScan& last = eight_copies[eight_copies.size() - 3];
  StatusOr<std::vector<KnnNeighbour>> nearest = eight->Neighbours(last.readings);
  ASSERT_TRUE(nearest.ok()) << nearest.status().ToString();
  ASSERT_FALSE(nearest->empty());
  EXPECT_EQ(nearest->front().scan, eight_copies.size() - 3);
  EXPECT_LT(nearest->front().distance, 1e-6);
}

}  // namespace
}  // namespace fabloc
