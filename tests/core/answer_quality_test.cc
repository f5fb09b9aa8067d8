// Tests of the answer-quality figures `fabloc eval` reports (core/answer_quality.h): the ROC AUC
// against hand-counted cases, the floor syntax, and coverage of accuracy radii.
#include "core/answer_quality.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace fabloc {
namespace {

TEST(AnswerQualityTest, RocAucCountsPairsAndHalvesTies) {
  EXPECT_DOUBLE_EQ(*RocAuc({0.9, 0.8, 0.1, 0.2}, {true, true, false, false}), 1.0);
  EXPECT_DOUBLE_EQ(*RocAuc({0.1, 0.2, 0.9, 0.8}, {true, true, false, false}), 0.0);
  // Positives 0.5 and 0.3 against negatives 0.4 and 0.5: pairs won 1 + 0.5 (tie) + 0 + 0 of 4.
  EXPECT_DOUBLE_EQ(*RocAuc({0.5, 0.3, 0.4, 0.5}, {true, true, false, false}), 1.5 / 4.0);
  EXPECT_FALSE(RocAuc({0.5, 0.3}, {true, true}).has_value()) << "no negative";
  EXPECT_FALSE(RocAuc({}, {}).has_value());
}

TEST(AnswerQualityTest, FloorIdParsesBuildingColonFloorAndNamesBadInput) {
  auto floor = ParseFloorId("1:-2");
  ASSERT_TRUE(floor.ok());
  EXPECT_EQ(floor->building, 1);
  EXPECT_EQ(floor->floor, -2);
  for (const char* bad : {"", "1", "1:", ":2", "a:2", "1:2x", "1:2:3"}) {
    auto parsed = ParseFloorId(bad);
    EXPECT_EQ(parsed.status().code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_THAT(parsed.status().message(), ::testing::HasSubstr("BUILDING:FLOOR")) << bad;
  }
}

TEST(AnswerQualityTest, WithoutFloorDropsOnlyThatBuildingsFloor) {
  std::vector<LabelledScan> scans(4);
  scans[0].location = {0, 1, 0, 0};
  scans[1].location = {1, 1, 0, 0};
  scans[2].location = {0, 2, 0, 0};
  scans[3].location = {0, 1, 5, 5};
  const auto kept = WithoutFloor(scans, FloorId{0, 1});
  ASSERT_EQ(kept.size(), 2u);
  EXPECT_EQ(kept[0].location.building, 1);
  EXPECT_EQ(kept[1].location.floor, 2);
}

TEST(AnswerQualityTest, CoverageIsTheShareOfErrorsWithinTheirRadius) {
  AnswerQualityAccumulator quality(FloorId{0, 3});
  auto answer = [](double x, double radius, double new_place) {
    LocalizeResult r;
    r.location = {0, 0, x, 0.0};
    r.accuracy_m = radius;
    r.new_place_probability = new_place;
    return r;
  };
  quality.Add({0, 0, 0.0, 0.0}, answer(3.0, 4.0, 0.1));  // error 3 within 4
  quality.Add({0, 0, 0.0, 0.0}, answer(5.0, 4.0, 0.2));  // error 5 beyond 4
  quality.Add({0, 3, 0.0, 0.0}, answer(1.0, 2.0, 0.9));  // on the unmapped floor
  quality.Add({0, 0, 0.0, 0.0}, answer(1.0, 0.0, 0.3));  // no radius: not counted
  EXPECT_DOUBLE_EQ(*quality.accuracy_coverage(), 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(*quality.mean_accuracy_m(), 10.0 / 3.0);
  EXPECT_DOUBLE_EQ(*quality.new_place_auc(), 1.0);
  EXPECT_FALSE(AnswerQualityAccumulator().new_place_auc().has_value());
}

}  // namespace
}  // namespace fabloc
