// Tests of the raw-RSSI kNN floor vote (core/knn_floor_vote.h): weight 0 and another building never
// move an answer, the weighted shares decide between the answer's floor and kNN's (a moved answer
// takes kNN's floor and position), the posterior answer reports the floor shares the vote weighs,
// the kNN answer its floor votes, and a model's Localize applies its fitted weight on a synthetic
// site whose floors the quantized answer confuses and raw RSSI tells apart.
#include "core/knn_floor_vote.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "core/knn_position.h"
#include "core/site_model.h"
#include "core/site_model_impl.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

LocalizeResult Answer(int32_t floor, double share, int32_t runner_up, double runner_up_share) {
  LocalizeResult r;
  r.location = Location{1, floor, 10.0, 20.0};
  r.floor_share = share;
  r.runner_up_floor = runner_up;
  r.runner_up_share = runner_up_share;
  return r;
}

KnnAnswer Knn(int32_t building, int32_t floor, std::vector<std::pair<int32_t, double>> votes) {
  KnnAnswer k;
  k.location = Location{building, floor, 30.0, 40.0};
  k.floor_votes = std::move(votes);
  return k;
}

TEST(KnnFloorVoteTest, WeightZeroAndAnotherBuildingKeepTheAnswer) {
  LocalizeResult r = Answer(2, 0.51, 3, 0.49);
  EXPECT_FALSE(VoteKnnFloor(Knn(1, 3, {{3, 1.0}}), 0.0, &r));
  EXPECT_FALSE(VoteKnnFloor(Knn(0, 3, {{3, 1.0}}), 1.0, &r));
  EXPECT_EQ(r.location.floor, 2);
  EXPECT_EQ(r.location.x, 10.0);
}

TEST(KnnFloorVoteTest, AMovedAnswersConfidenceIsItsNewFloorsMass) {
  // The building holds 0.8 of the mass: floor 2 at 0.6 of it (confidence 0.48), floor 3 at 0.4.
  const KnnAnswer knn = Knn(1, 3, {{3, 0.8}, {2, 0.2}});
  LocalizeResult moved = Answer(2, 0.6, 3, 0.4);
  moved.confidence = 0.48;
  ASSERT_TRUE(VoteKnnFloor(knn, 0.3, &moved));
  // Floor 3 scores 0.7 * 0.4 + 0.3 * 0.8 = 0.52 of the building's 0.8.
  EXPECT_NEAR(moved.confidence, 0.416, 1e-12);
  LocalizeResult sure_knn = Answer(2, 0.6, 3, 0.4);
  sure_knn.confidence = 0.48;
  ASSERT_TRUE(VoteKnnFloor(Knn(1, 3, {{3, 1.0}}), 0.75, &sure_knn));
  // 0.25 * 0.4 + 0.75 * 1.0 = 0.85 of 0.8.
  EXPECT_NEAR(sure_knn.confidence, 0.68, 1e-12);
}

TEST(KnnFloorVoteTest, TheWeightedSharesDecide) {
  // The answer: floor 2 at 0.6, floor 3 at 0.4; kNN: floor 3 at 0.8, floor 2 at 0.2. At weight w
  // floor 3 wins when 0.4 + 0.4 w > 0.6 - 0.4 w, that is w > 0.25.
  const KnnAnswer knn = Knn(1, 3, {{3, 0.8}, {2, 0.2}});
  LocalizeResult kept = Answer(2, 0.6, 3, 0.4);
  EXPECT_FALSE(VoteKnnFloor(knn, 0.2, &kept));
  EXPECT_EQ(kept.location.floor, 2);
  LocalizeResult moved = Answer(2, 0.6, 3, 0.4);
  EXPECT_TRUE(VoteKnnFloor(knn, 0.3, &moved));
  EXPECT_EQ(moved.location.building, 1);
  EXPECT_EQ(moved.location.floor, 3);
  EXPECT_EQ(moved.location.x, 30.0);
  EXPECT_EQ(moved.location.y, 40.0);
  EXPECT_TRUE(moved.floor_from_knn_vote);
  EXPECT_FALSE(kept.floor_from_knn_vote);
  // kNN's floor that is not the answer's runner-up has share 0 for the answer: floor 3 wins when
  // 0.8 w > 0.6 - 0.4 w, that is w > 0.5.
  LocalizeResult third = Answer(2, 0.6, 4, 0.4);
  EXPECT_FALSE(VoteKnnFloor(knn, 0.3, &third));
  EXPECT_TRUE(VoteKnnFloor(knn, 0.6, &third));
}

TEST(KnnFloorVoteTest, ApplyKnnAnswerBlendsOnlyWhereTheFloorIsKept) {
  AnswerOptions options;
  options.raw_knn_share = 0.5;
  options.knn_floor_weight = 0.5;
  LocalizeResult same = Answer(3, 0.6, 2, 0.4);
  ApplyKnnAnswer(Knn(1, 3, {{3, 1.0}}), options, &same);
  EXPECT_EQ(same.location.x, 20.0);
  LocalizeResult moved = Answer(2, 0.55, 3, 0.45);
  ApplyKnnAnswer(Knn(1, 3, {{3, 0.9}, {2, 0.1}}), options, &moved);
  EXPECT_EQ(moved.location.floor, 3);
  EXPECT_EQ(moved.location.x, 30.0);
  EXPECT_FALSE(UsesRawKnn(AnswerOptions()));
  AnswerOptions vote_only;
  vote_only.knn_floor_weight = 0.25;
  EXPECT_TRUE(UsesRawKnn(vote_only));
}

// A building of two stacked floors that hear the same access points at the same places, floor 1
// kShiftDb weaker (less than the 10 dB bins' width, so the quantized answer is often unsure of the
// floor, and raw RSSI less so), each reading with its own noise. Training takes the even scans of
// each place, queries (`queries`) the odd ones.
constexpr double kShiftDb = 5.0;
std::vector<LabelledScan> StackedFloors(bool queries) {
  const std::vector<LabelledScan> ground =
      testing::MakeSyntheticSite({.buildings = 1, .floors = 1, .locations_per_floor = 12, .scans_per_location = 8});
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 2.0);
  std::vector<LabelledScan> out;
  for (int floor : {0, 1}) {
    for (size_t i = 0; i < ground.size(); ++i) {
      LabelledScan s = ground[i];
      s.location.floor = floor;
      for (Reading& r : s.readings) r.rssi_dbm = std::round(r.rssi_dbm - floor * kShiftDb + noise(rng));
      if ((i % 2 == 1) == queries) out.push_back(std::move(s));
    }
  }
  return out;
}

TrainOptions TenDbBins() {
  TrainOptions options;
  options.bins.width_dbm = 10.0;
  return options;
}

TEST(KnnFloorVoteTest, TheAnswerReportsTheFloorSharesAndKnnItsVotes) {
  auto built = BuildModelImpl(StackedFloors(false), TenDbBins(), DetectorParams{0.61, 0.003});
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  const SiteModel model(*built);
  size_t unsure = 0;
  for (const LabelledScan& q : StackedFloors(true)) {
    auto a = model.Localize(q.readings, LocalizeOptions());
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    EXPECT_GT(a->floor_share, 0.0);
    EXPECT_GE(a->floor_share, a->runner_up_share);
    EXPECT_LE(a->floor_share + a->runner_up_share, 1.0 + 1e-12);
    if (a->runner_up_share > 0.0) {
      EXPECT_NE(a->runner_up_floor, a->location.floor);
      ++unsure;
    }
    auto knn = (*built)->knn->Localize(q.readings);
    ASSERT_TRUE(knn.ok());
    double votes = 0.0, own = 0.0;
    for (const auto& [floor, share] : knn->floor_votes) {
      votes += share;
      if (floor == knn->location.floor) own = share;
    }
    EXPECT_NEAR(votes, 1.0, 1e-12);
    for (const auto& vote : knn->floor_votes) EXPECT_LE(vote.second, own);
  }
  EXPECT_GT(unsure, 0u);
  LocalizeOptions top1;
  top1.answer = AnswerMode::kTop1;
  EXPECT_EQ(model.Localize(StackedFloors(true)[0].readings, top1)->floor_share, 0.0);
}

// Where raw RSSI tells the floors apart better than the answer's bins, the model's weight moves
// wrong floors to kNN's and no more answers off their floor than it fixes; top-1 is never moved.
TEST(KnnFloorVoteTest, LocalizeAppliesTheModelsWeight) {
  auto built = BuildModelImpl(StackedFloors(false), TenDbBins(), DetectorParams{0.61, 0.003});
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  const SiteModel alone(*built);
  auto impl = std::make_shared<SiteModel::Impl>(**built);
  impl->answer.knn_floor_weight = 0.75;
  const SiteModel voted(impl);
  LocalizeOptions top1;
  top1.answer = AnswerMode::kTop1;
  int right_alone = 0, right_voted = 0, moved = 0;
  for (const LabelledScan& q : StackedFloors(true)) {
    auto a = alone.Localize(q.readings, LocalizeOptions());
    auto v = voted.Localize(q.readings, LocalizeOptions());
    auto knn = impl->knn->Localize(q.readings);
    ASSERT_TRUE(a.ok() && v.ok() && knn.ok());
    right_alone += a->location.floor == q.location.floor ? 1 : 0;
    right_voted += v->location.floor == q.location.floor ? 1 : 0;
    if (v->location.floor != a->location.floor) {
      ++moved;
      EXPECT_EQ(v->location.floor, knn->location.floor);
      EXPECT_DOUBLE_EQ(v->location.x, knn->location.x);
    }
    EXPECT_EQ(voted.Localize(q.readings, top1)->location.floor, alone.Localize(q.readings, top1)->location.floor);
  }
  EXPECT_GT(moved, 0);
  EXPECT_GT(right_voted, right_alone);
}

}  // namespace
}  // namespace fabloc
