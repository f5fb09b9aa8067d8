// Tests of the kNN answer at the scan's best RSSI shift (core/knn_gain_offset.h): range 0 is the
// plain kNN answer, the kept shift's neighbours are never farther than the unshifted ones, and on a
// synthetic site queried by a phone 10 dB weaker than the survey's the search finds the survey's
// gain back and errs less than the plain answer; bad readings are refused as Localize refuses them.
#include "core/knn_gain_offset.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

std::vector<LabelledScan> Shifted(std::vector<LabelledScan> scans, double db) {
  for (LabelledScan& s : scans) {
    for (Reading& r : s.readings) r.rssi_dbm += db;
  }
  return scans;
}

double Error(const Location& a, const Location& b) { return std::hypot(a.x - b.x, a.y - b.y); }

TEST(KnnGainOffsetTest, RangeZeroIsThePlainAnswerAndTheKeptShiftIsNeverFarther) {
  const auto site = testing::MakeSyntheticSite({.scans_per_location = 6});
  std::vector<LabelledScan> train, queries;
  for (size_t i = 0; i < site.size(); ++i) (i % 3 == 0 ? queries : train).push_back(site[i]);
  auto knn = KnnLocalizer::Build(train, KnnOptions());
  ASSERT_TRUE(knn.ok());
  for (const LabelledScan& q : queries) {
    auto plain = (*knn)->Localize(q.readings);
    auto zero = LocalizeAtBestOffset(**knn, q.readings, 0.0);
    auto searched = LocalizeAtBestOffset(**knn, q.readings, 10.0);
    ASSERT_TRUE(plain.ok() && zero.ok() && searched.ok());
    EXPECT_EQ(zero->location.x, plain->location.x);
    EXPECT_EQ(zero->mean_distance, plain->mean_distance);
    EXPECT_LE(searched->mean_distance, plain->mean_distance);
  }
}

TEST(KnnGainOffsetTest, AWeakerPhoneIsAnsweredAtTheSurveysGain) {
  const auto site = testing::MakeSyntheticSite({.locations_per_floor = 12, .scans_per_location = 6});
  std::vector<LabelledScan> train, queries;
  for (size_t i = 0; i < site.size(); ++i) (i % 3 == 0 ? queries : train).push_back(site[i]);
  auto knn = KnnLocalizer::Build(train, KnnOptions());
  ASSERT_TRUE(knn.ok());
  double plain_error = 0.0, searched_error = 0.0, survey_gain_error = 0.0;
  for (const LabelledScan& q : Shifted(queries, -10.0)) {
    auto plain = (*knn)->Localize(q.readings);
    auto searched = LocalizeAtBestOffset(**knn, q.readings, 10.0);
    auto survey_gain = (*knn)->Localize(Shifted({q}, 10.0)[0].readings);
    ASSERT_TRUE(plain.ok() && searched.ok() && survey_gain.ok());
    plain_error += Error(plain->location, q.location);
    searched_error += Error(searched->location, q.location);
    survey_gain_error += Error(survey_gain->location, q.location);
  }
  EXPECT_LT(searched_error, plain_error);
  EXPECT_LE(searched_error, survey_gain_error * 1.05);
}

TEST(KnnGainOffsetTest, BadReadingsAreRefusedAsLocalizeRefusesThem) {
  auto knn = KnnLocalizer::Build(testing::MakeSyntheticSite({}), KnnOptions());
  ASSERT_TRUE(knn.ok());
  const std::vector<Reading> bad{{"ap-0-0-0", std::numeric_limits<double>::quiet_NaN()}};
  auto answer = LocalizeAtBestOffset(**knn, bad, 10.0);
  EXPECT_EQ(answer.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(answer.status().message(), ::testing::HasSubstr("ap-0-0-0"));
}

}  // namespace
}  // namespace fabloc
