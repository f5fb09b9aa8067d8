// Fitting the tracking filter again on a stored model (RefitTrackFilter): it must fit what training
// fitted, so that `fabloc eval --model M --refit-track` measures what a retrain would serve.
#include "core/track_fitting.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "core/csv_dataset.h"
#include "core/site_model_impl.h"

namespace fabloc {
namespace {

std::vector<LabelledScan> BundledScans(size_t rows) {
  auto scans = LoadUjiCsvFile(std::string(FABLOC_SOURCE_DIR) + "/data/ujiindoorloc-training.csv.gz");
  EXPECT_TRUE(scans.ok()) << scans.status().ToString();
  if (!scans.ok()) return {};
  scans->resize(std::min(rows, scans->size()));
  return std::move(scans).value();
}

TrainOptions FixedDetector() {
  TrainOptions options;
  options.detector = DetectorParams{0.3, 0.01};
  options.split.seed = 5;
  options.trained_at_unix_ms = 1'765'000'000'000;
  return options;
}

TEST(RefitTrackFilterTest, FitsWhatTrainingFittedByteForByte) {
  const std::vector<LabelledScan> scans = BundledScans(3000);
  ASSERT_FALSE(scans.empty());
  auto trained = SiteModel::Train(scans, FixedDetector());
  ASSERT_TRUE(trained.ok()) << trained.status().ToString();
  TrackFit fit;
  auto refit = RefitTrackFilter(**trained, scans, &fit);
  ASSERT_TRUE(refit.ok()) << refit.status().ToString();
  EXPECT_TRUE(fit.fitted);
  EXPECT_GT(fit.held_out_steps, 0u);
  EXPECT_EQ((*refit)->Serialize(), (*trained)->Serialize());
  EXPECT_EQ((*refit)->impl().track_key, (*trained)->impl().track_key);
}

// The fit replays several folds, each holding out other users, and keeps a filter only where every
// fold's held-out tracks gain from it.
TEST(FitTrackParamsTest, AChosenFilterGainsOnEveryFold) {
  const std::vector<LabelledScan> scans = BundledScans(3000);
  ASSERT_FALSE(scans.empty());
  const TrainOptions options = FixedDetector();
  auto fit = FitTrackParams(scans, options, *options.detector, AnswerOptions());
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  ASSERT_TRUE(fit->fitted);
  EXPECT_GE(fit->folds, 2u);
  if (fit->params.enabled) {
    EXPECT_LE(fit->worst_fold_ratio, 0.99);
    EXPECT_LT(fit->tracked_mean_error_m, fit->single_mean_error_m);
    EXPECT_GE(fit->tracked_score + 1e-12, fit->single_score);
  } else {
    EXPECT_EQ(fit->tracked_mean_error_m, fit->single_mean_error_m);
  }
}

}  // namespace
}  // namespace fabloc
