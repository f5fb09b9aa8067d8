// Tests of the kNN position a site model carries (core/knn_position.h): its compact training scans
// answer as the kNN baseline over the raw scans, malformed ones are refused with what is wrong,
// the blend moves only an answer on kNN's floor, and a model's Localize and a track's first scan
// apply its fitted share.
#include "core/knn_position.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "core/site_model.h"
#include "core/site_model_impl.h"
#include "core/track_filter.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

using ::testing::HasSubstr;

TEST(KnnPositionTest, CompactScansAnswerAsTheBaselineOverTheRawScans) {
  const auto scans = testing::MakeSyntheticSite({});
  const Vocabulary vocabulary = VocabularyFromScans(scans);
  const KnnScans compact = KnnScans::From(scans, vocabulary);
  ASSERT_EQ(compact.size(), scans.size());
  ASSERT_TRUE(compact.Validate(vocabulary.size()).ok());
  auto from_compact = compact.BuildLocalizer(vocabulary);
  ASSERT_TRUE(from_compact.ok()) << from_compact.status().ToString();
  auto baseline = KnnLocalizer::Build(scans, KnnOptions());
  ASSERT_TRUE(baseline.ok());
  const auto queries = testing::MakeSyntheticSite({.seed = 9});
  for (const LabelledScan& q : queries) {
    auto a = (*from_compact)->Localize(q.readings);
    auto b = (*baseline)->Localize(q.readings);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->location.building, b->location.building);
    EXPECT_EQ(a->location.floor, b->location.floor);
    EXPECT_DOUBLE_EQ(a->location.x, b->location.x);
    EXPECT_DOUBLE_EQ(a->location.y, b->location.y);
  }
}

TEST(KnnPositionTest, MalformedScansAreRefusedNamingWhatIsWrong) {
  const auto scans = testing::MakeSyntheticSite({});
  const Vocabulary vocabulary = VocabularyFromScans(scans);
  const KnnScans good = KnnScans::From(scans, vocabulary);
  KnnScans short_offsets = good;
  short_offsets.offsets.pop_back();
  EXPECT_THAT(short_offsets.Validate(vocabulary.size()).message(), HasSubstr("do not agree"));
  KnnScans bad_ap = good;
  bad_ap.aps[3] = static_cast<uint32_t>(vocabulary.size());
  EXPECT_THAT(bad_ap.Validate(vocabulary.size()).message(), HasSubstr("reading 3"));
  KnnScans bad_rssi = good;
  bad_rssi.rssi_dbm[5] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THAT(bad_rssi.Validate(vocabulary.size()).message(), HasSubstr("reading 5"));
  KnnScans bad_position = good;
  bad_position.locations[2].x = std::numeric_limits<double>::infinity();
  EXPECT_THAT(bad_position.Validate(vocabulary.size()).message(), HasSubstr("scan 2"));
  KnnScans decreasing = good;
  std::swap(decreasing.offsets[1], decreasing.offsets[2]);
  EXPECT_FALSE(decreasing.Validate(vocabulary.size()).ok());
}

TEST(KnnPositionTest, BlendMovesOnlyAnAnswerOnTheKnnFloor) {
  Location answer{1, 2, 10.0, 20.0};
  BlendKnnPosition(Location{1, 2, 20.0, 40.0}, 0.25, &answer);
  EXPECT_DOUBLE_EQ(answer.x, 12.5);
  EXPECT_DOUBLE_EQ(answer.y, 25.0);
  EXPECT_EQ(answer.building, 1);
  EXPECT_EQ(answer.floor, 2);
  for (const Location& elsewhere : {Location{1, 3, 20.0, 40.0}, Location{0, 2, 20.0, 40.0}}) {
    Location kept{1, 2, 10.0, 20.0};
    BlendKnnPosition(elsewhere, 0.5, &kept);
    EXPECT_EQ(kept.x, 10.0);
    EXPECT_EQ(kept.y, 20.0);
  }
}

// A model's posterior answer takes its fitted share of the kNN position; top-1 never does.
TEST(KnnPositionTest, LocalizeAppliesTheModelsShare) {
  const auto scans = testing::MakeSyntheticSite({});
  // Built as tuning's fold models are, which keep the kNN database to fit the share on.
  auto built = BuildModelImpl(scans, TrainOptions(), DetectorParams{0.61, 0.003});
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  ASSERT_NE((*built)->knn, nullptr);
  auto trained = std::make_shared<const SiteModel>(*built);
  auto impl = std::make_shared<SiteModel::Impl>(**built);
  impl->answer.raw_knn_share = 0.5;
  const SiteModel shared(impl);
  LocalizeOptions top1;
  top1.answer = AnswerMode::kTop1;
  size_t moved = 0;
  for (const LabelledScan& q : testing::MakeSyntheticSite({.seed = 5})) {
    auto alone = trained->Localize(q.readings, LocalizeOptions());
    auto blended = shared.Localize(q.readings, LocalizeOptions());
    auto knn = impl->knn->Localize(q.readings);
    ASSERT_TRUE(alone.ok() && blended.ok() && knn.ok());
    Location expected = alone->location;
    BlendKnnPosition(knn->location, 0.5, &expected);
    EXPECT_EQ(blended->location.floor, alone->location.floor);
    EXPECT_DOUBLE_EQ(blended->location.x, expected.x);
    EXPECT_DOUBLE_EQ(blended->location.y, expected.y);
    moved += blended->location.x != alone->location.x ? 1 : 0;
    EXPECT_EQ(shared.Localize(q.readings, top1)->location.x, trained->Localize(q.readings, top1)->location.x);
  }
  EXPECT_GT(moved, 0u);
}

// A fresh track's answer is the scan's own single-scan answer, the kNN share included.
TEST(KnnPositionTest, AFreshTrackAnswersWithTheModelsShare) {
  auto built = BuildModelImpl(testing::MakeSyntheticSite({}), TrainOptions(), DetectorParams{0.61, 0.003});
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  auto impl = std::make_shared<SiteModel::Impl>(**built);
  impl->answer.raw_knn_share = 0.75;
  const SiteModel shared(impl);
  auto unshared_impl = std::make_shared<SiteModel::Impl>(**built);
  const SiteModel unshared(unshared_impl);
  size_t moved = 0;
  for (const LabelledScan& q : testing::MakeSyntheticSite({.seed = 5})) {
    auto single = shared.Localize(q.readings, LocalizeOptions());
    auto tracked = LocalizeTracked(shared, q.readings, LocalizeOptions(), TrackState(), 0.0, 1000);
    auto without = LocalizeTracked(unshared, q.readings, LocalizeOptions(), TrackState(), 0.0, 1000);
    ASSERT_TRUE(single.ok() && tracked.ok() && without.ok());
    EXPECT_EQ(tracked->result.location.floor, single->location.floor);
    EXPECT_DOUBLE_EQ(tracked->result.location.x, single->location.x);
    EXPECT_DOUBLE_EQ(tracked->result.location.y, single->location.y);
    moved += tracked->result.location.x != without->result.location.x ? 1 : 0;
  }
  EXPECT_GT(moved, 0u);
}

}  // namespace
}  // namespace fabloc
