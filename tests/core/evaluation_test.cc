// Tests of the metrics on hand-made cases worked out by hand, and of the held-out split: whole
// users (else phones) are held out, every scan lands in exactly one side, and a seed reproduces it.
#include "core/evaluation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

Location At(int32_t building, int32_t floor, double x, double y) { return Location{building, floor, x, y}; }

TEST(MetricsTest, HandWorkedCase) {
  MetricsAccumulator acc;
  acc.Add(At(0, 1, 100, 200), At(0, 1, 103, 204));   // right, 5 m off
  acc.Add(At(0, 1, 100, 200), At(0, 3, 100, 200));   // two floors off, 0 m: EvAAL 8
  acc.Add(At(1, 0, 0, 0), At(2, 0, 6, 8));           // wrong building, 10 m: EvAAL 60
  acc.Add(At(2, 4, 4864000.5, 10), At(2, 4, 4864001.5, 10));  // right, 1 m off (needs doubles)
  const EvalMetrics m = acc.Finish();
  EXPECT_EQ(m.scans, 4u);
  EXPECT_DOUBLE_EQ(m.score, 0.5);
  EXPECT_DOUBLE_EQ(m.e_d_m, 3.0);  // mean over the two right answers only
  EXPECT_DOUBLE_EQ(m.building_accuracy, 0.75);
  EXPECT_DOUBLE_EQ(m.floor_accuracy, 0.75);  // the wrong building's floor number matches
  EXPECT_DOUBLE_EQ(m.mean_error_m, 4.0);
  EXPECT_DOUBLE_EQ(m.p75_error_m, 5.0);  // errors 0, 1, 5, 10: the third of four
  EXPECT_DOUBLE_EQ(m.evaal_error_m, (5.0 + 8.0 + 60.0 + 1.0) / 4.0);
}

TEST(MetricsTest, WrongBuildingAndFloorBothPay) {
  MetricsAccumulator acc;
  acc.Add(At(0, 0, 0, 0), At(1, 2, 3, 4));
  const EvalMetrics m = acc.Finish();
  EXPECT_DOUBLE_EQ(m.score, 0.0);
  EXPECT_DOUBLE_EQ(m.e_d_m, 0.0);  // no right answers: defined as 0, not NaN
  EXPECT_DOUBLE_EQ(m.building_accuracy, 0.0);
  EXPECT_DOUBLE_EQ(m.floor_accuracy, 0.0);
  EXPECT_DOUBLE_EQ(m.evaal_error_m, 5.0 + 8.0 + 50.0);
  EXPECT_DOUBLE_EQ(m.p75_error_m, 5.0);
}

TEST(MetricsTest, SeventyFifthPercentileIsTheNearestRank) {
  MetricsAccumulator acc;
  for (int e = 1; e <= 10; ++e) acc.Add(At(0, 0, 0, 0), At(0, 0, e, 0));
  EXPECT_DOUBLE_EQ(acc.Finish().p75_error_m, 8.0);  // ceil(0.75 * 10) = 8th smallest
  EXPECT_DOUBLE_EQ(acc.Finish().mean_error_m, 5.5);
  EXPECT_DOUBLE_EQ(acc.Finish().score, 1.0);
}

TEST(MetricsTest, NoScansGiveZeros) {
  const EvalMetrics m = MetricsAccumulator().Finish();
  EXPECT_EQ(m.scans, 0u);
  EXPECT_EQ(m.score, 0.0);
  EXPECT_EQ(m.mean_error_m, 0.0);
  EXPECT_EQ(m.evaal_error_m, 0.0);
}

// Both sides together are every index exactly once.
void ExpectPartition(const HeldOutSplit& split, size_t n) {
  std::vector<size_t> all = split.train;
  all.insert(all.end(), split.held_out.begin(), split.held_out.end());
  std::sort(all.begin(), all.end());
  ASSERT_EQ(all.size(), n);
  for (size_t i = 0; i < n; ++i) ASSERT_EQ(all[i], i);
}

template <typename Key>
std::set<int32_t> Groups(const std::vector<LabelledScan>& scans, const std::vector<size_t>& idx, Key key) {
  std::set<int32_t> groups;
  for (size_t i : idx) groups.insert(key(scans[i]));
  return groups;
}

TEST(SplitByUserOrPhoneTest, HoldsOutWholeUsers) {
  testing::SyntheticSiteOptions site;
  site.users = 9;
  auto scans = testing::MakeSyntheticSite(site);
  // Phones shared across users, so a split by phone would look different.
  for (size_t i = 0; i < scans.size(); ++i) scans[i].phone_id = static_cast<int32_t>(i % 2);
  auto user = [](const LabelledScan& s) { return s.user_id; };
  for (uint64_t seed : {1u, 7u, 99u}) {
    const HeldOutSplit split = SplitByUserOrPhone(scans, 0.2, seed);
    ExpectPartition(split, scans.size());
    const auto held = Groups(scans, split.held_out, user);
    const auto train = Groups(scans, split.train, user);
    EXPECT_FALSE(held.empty());
    EXPECT_FALSE(train.empty());
    for (int32_t u : held) EXPECT_EQ(train.count(u), 0u) << "user " << u << " on both sides";
    EXPECT_GE(split.held_out.size(), static_cast<size_t>(std::ceil(0.2 * scans.size())));
    EXPECT_LT(split.held_out.size(), scans.size() / 2);  // stops once enough is held out
  }
}

TEST(SplitByUserOrPhoneTest, SeedReproducesAndVaries) {
  testing::SyntheticSiteOptions site;
  site.users = 12;
  auto scans = testing::MakeSyntheticSite(site);
  const HeldOutSplit a = SplitByUserOrPhone(scans, 0.2, 7);
  const HeldOutSplit b = SplitByUserOrPhone(scans, 0.2, 7);
  EXPECT_EQ(a.held_out, b.held_out);
  EXPECT_EQ(a.train, b.train);
  std::set<std::vector<size_t>> distinct;
  for (uint64_t seed = 1; seed <= 8; ++seed) distinct.insert(SplitByUserOrPhone(scans, 0.2, seed).held_out);
  EXPECT_GT(distinct.size(), 1u);
}

TEST(SplitByUserOrPhoneTest, FallsBackToWholePhones) {
  auto scans = testing::MakeSyntheticSite({});
  for (size_t i = 0; i < scans.size(); ++i) {
    scans[i].user_id = i % 5 == 0 ? 3 : -1;  // one user known: too few to split by
    scans[i].phone_id = static_cast<int32_t>(i % 6);
  }
  const HeldOutSplit split = SplitByUserOrPhone(scans, 0.25, 7);
  ExpectPartition(split, scans.size());
  auto phone = [](const LabelledScan& s) { return s.phone_id; };
  const auto held = Groups(scans, split.held_out, phone);
  const auto train = Groups(scans, split.train, phone);
  EXPECT_FALSE(held.empty());
  for (int32_t p : held) EXPECT_EQ(train.count(p), 0u) << "phone " << p << " on both sides";
  EXPECT_GE(split.held_out.size(), static_cast<size_t>(std::ceil(0.25 * scans.size())));
}

TEST(SplitByUserOrPhoneTest, NeverHoldsOutEveryGroup) {
  auto scans = testing::MakeSyntheticSite({});  // 3 users
  const HeldOutSplit split = SplitByUserOrPhone(scans, 0.95, 7);
  ExpectPartition(split, scans.size());
  EXPECT_FALSE(split.train.empty());
  EXPECT_FALSE(split.held_out.empty());
}

TEST(SplitByUserOrPhoneTest, WithoutUsersOrPhonesDrawsScans) {
  auto scans = testing::MakeSyntheticSite({});
  for (auto& s : scans) s.user_id = s.phone_id = -1;
  const HeldOutSplit split = SplitByUserOrPhone(scans, 0.2, 7);
  ExpectPartition(split, scans.size());
  EXPECT_EQ(split.held_out.size(), static_cast<size_t>(std::ceil(0.2 * scans.size())));
}

}  // namespace
}  // namespace fabloc
