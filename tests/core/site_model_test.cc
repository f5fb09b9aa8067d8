// Tests of SiteModel training: a seed reproduces the model byte for byte, the facts in info() match
// the training data, WithDetector equals training with that detector, and bad input is refused.
#include "core/site_model.h"
#include "core/site_model_impl.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "core/training_split.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

using ::testing::HasSubstr;

constexpr int64_t kTrainedAt = 1'712'345'678'901;

TrainOptions FixedOptions(uint64_t seed) {
  TrainOptions options;
  options.detector = DetectorParams{0.45, 0.002};
  options.split.seed = seed;
  options.trained_at_unix_ms = kTrainedAt;
  return options;
}

std::shared_ptr<const SiteModel> Train(const std::vector<LabelledScan>& scans, const TrainOptions& options) {
  auto model = SiteModel::Train(scans, options);
  EXPECT_TRUE(model.ok()) << model.status().ToString();
  return model.ok() ? *model : nullptr;
}

TEST(SiteModelTest, SameSeedAndTimeGiveByteIdenticalModels) {
  auto scans = testing::MakeSyntheticSite({});
  TrainOptions one_thread = FixedOptions(7);
  one_thread.threads = 1;
  TrainOptions two_threads = FixedOptions(7);
  two_threads.threads = 2;
  auto a = Train(scans, one_thread);
  auto b = Train(scans, two_threads);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->Serialize(), b->Serialize());
}

TEST(SiteModelTest, DifferentSeedsGiveDifferentModels) {
  auto scans = testing::MakeSyntheticSite({});
  auto a = Train(scans, FixedOptions(7));
  auto b = Train(scans, FixedOptions(8));
  ASSERT_TRUE(a && b);
  EXPECT_NE(a->Serialize(), b->Serialize());
  EXPECT_EQ(a->info().seed, 7u);
  EXPECT_EQ(b->info().seed, 8u);
}

TEST(SiteModelTest, UnsetTrainingTimeIsNow) {
  auto scans = testing::MakeSyntheticSite({});
  TrainOptions options = FixedOptions(7);
  options.trained_at_unix_ms.reset();
  auto model = Train(scans, options);
  ASSERT_NE(model, nullptr);
  // 2024-01-01: any clock this runs on is later; a zero or garbage stamp is not.
  EXPECT_GT(model->info().trained_at_unix_ms, 1'704'067'200'000);
}

TEST(SiteModelTest, InfoDescribesTheTrainingData) {
  auto scans = testing::MakeSyntheticSite({});
  std::set<std::string> bssids;
  for (const auto& s : scans)
    for (const auto& r : s.readings) bssids.insert(r.bssid);
  for (double width : {5.0, 10.0}) {
    TrainOptions options = FixedOptions(3);
    options.bins.width_dbm = width;
    auto model = Train(scans, options);
    ASSERT_NE(model, nullptr);
    const ModelInfo& info = model->info();
    const uint32_t bins = width == 5.0 ? 22 : 11;
    EXPECT_EQ(info.access_points, bssids.size());
    EXPECT_EQ(info.features, bssids.size() * bins);
    EXPECT_EQ(model->encoder().bins_per_ap(), static_cast<int>(bins));
    EXPECT_EQ(info.places, SplitForTraining(scans, options.split).places.size());
    EXPECT_EQ(info.training_scans, scans.size());
    EXPECT_GT(info.tree_edges, 0u);
    EXPECT_LT(info.tree_edges, info.features);
    EXPECT_EQ(info.bins.width_dbm, width);
    EXPECT_EQ(info.bins.lower_dbm, -110.0);
    EXPECT_EQ(info.detector.pzge, 0.45);
    EXPECT_EQ(info.detector.pzgne, 0.002);
    EXPECT_FALSE(info.tuned);
    EXPECT_EQ(info.seed, 3u);
    EXPECT_EQ(info.trained_at_unix_ms, kTrainedAt);
    EXPECT_GE(info.train_seconds, 0.0);
    // Resident size covers at least the tree's three probabilities per feature.
    EXPECT_GT(model->MemoryBytes(), static_cast<size_t>(info.features) * 3 * sizeof(double));
  }
}

TEST(SiteModelTest, TrainingWithoutDetectorTunesIt) {
  testing::SyntheticSiteOptions site;
  site.locations_per_floor = 5;
  site.scans_per_location = 3;
  auto scans = testing::MakeSyntheticSite(site);
  TrainOptions options = FixedOptions(1);
  options.detector.reset();
  auto model = Train(scans, options);
  ASSERT_NE(model, nullptr);
  EXPECT_TRUE(model->info().tuned);
  EXPECT_TRUE(model->info().detector.Validate().ok());
}

TEST(SiteModelTest, WithDetectorEqualsTrainingWithThatDetector) {
  auto scans = testing::MakeSyntheticSite({});
  TrainOptions options = FixedOptions(5);
  auto base = Train(scans, options);
  options.detector = DetectorParams{0.8, 0.01};
  auto direct = Train(scans, options);
  ASSERT_TRUE(base && direct);
  auto swapped = base->WithDetector(DetectorParams{0.8, 0.01});
  EXPECT_EQ(swapped->info().detector.pzge, 0.8);
  EXPECT_EQ(base->info().detector.pzge, 0.45);  // the original is untouched
  // The same tables and places; only the accuracy radii differ, which training calibrates at its
  // detector and WithDetector (without training scans) keeps.
  EXPECT_EQ(swapped->impl().places.offsets(), direct->impl().places.offsets());
  EXPECT_EQ(swapped->impl().tables.entry_base(), direct->impl().tables.entry_base());
  LocalizeOptions lo;
  lo.top_k = 3;
  for (size_t i = 0; i < scans.size(); i += 7) {
    auto a = swapped->Localize(scans[i].readings, lo);
    auto b = direct->Localize(scans[i].readings, lo);
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_EQ(a->matches.size(), b->matches.size());
    for (size_t m = 0; m < a->matches.size(); ++m) {
      EXPECT_EQ(a->matches[m].place_id, b->matches[m].place_id);
      EXPECT_EQ(a->matches[m].log_likelihood, b->matches[m].log_likelihood);
    }
  }
}

TEST(SiteModelTest, RejectsUnusableTrainingInput) {
  auto scans = testing::MakeSyntheticSite({});
  TrainOptions bad_detector = FixedOptions(1);
  bad_detector.detector = DetectorParams{0.01, 0.2};  // false positives above detections
  EXPECT_EQ(SiteModel::Train(scans, bad_detector).status().code(), StatusCode::kInvalidArgument);
  TrainOptions bad_bins = FixedOptions(1);
  bad_bins.bins.width_dbm = 0.0;
  auto bins = SiteModel::Train(scans, bad_bins);
  EXPECT_EQ(bins.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(bins.status().message(), HasSubstr("width_dbm"));
  std::vector<LabelledScan> silent(3);
  EXPECT_EQ(SiteModel::Train(silent, FixedOptions(1)).status().code(), StatusCode::kInvalidArgument);
  std::vector<LabelledScan> one = {scans[0]};
  EXPECT_EQ(SiteModel::Train(one, FixedOptions(1)).status().code(), StatusCode::kInvalidArgument);
  std::vector<LabelledScan> nan = scans;
  nan[4].readings[0].rssi_dbm = std::nan("");
  auto rejected = SiteModel::Train(nan, FixedOptions(1));
  EXPECT_EQ(rejected.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(rejected.status().message(), HasSubstr("scans[4]"));
}

}  // namespace
}  // namespace fabloc
