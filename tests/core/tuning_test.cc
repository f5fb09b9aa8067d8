// TuneDetector's record of what it scored: the surface has one point per setting evaluated, on
// the paper's lattice, the chosen detector is its best point, and SiteModel::Train hands the same
// surface on in ModelInfo (and none when the detector is given).
#include "core/tuning.h"

#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <set>
#include <utility>

#include "core/answer_quality.h"
#include "core/site_model_impl.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

std::vector<LabelledScan> Site() {
  testing::SyntheticSiteOptions o;
  o.users = 4;
  o.locations_per_floor = 10;
  return testing::MakeSyntheticSite(o);
}

TEST(TuningTest, SurfaceHoldsEveryScoredSettingAndTheChosenOneIsItsBest) {
  const std::vector<LabelledScan> scans = Site();
  TrainOptions options;
  options.threads = 2;
  StatusOr<TuningResult> tuned = TuneDetector(scans, options);
  ASSERT_TRUE(tuned.ok()) << tuned.status().ToString();
  ASSERT_GT(tuned->points_evaluated, 100u);
  ASSERT_EQ(tuned->surface.size(), tuned->points_evaluated);
  std::set<std::pair<long, long>> distinct;
  const TuningPoint* best = nullptr;
  for (const TuningPoint& p : tuned->surface) {
    EXPECT_GE(p.ln_pzge, -4.01 - 1e-9);  // 80 lattice steps down from -0.01
    EXPECT_LE(p.ln_pzge, -0.01 + 1e-9);
    EXPECT_GE(p.ln_pzgne, -8.0 - 1e-9);
    EXPECT_LE(p.ln_pzgne, -2.0 + 1e-9);
    EXPECT_LT(p.ln_pzgne, p.ln_pzge);
    EXPECT_TRUE(p.spacing == 0.5 || p.spacing == 0.25 || p.spacing == 0.1 || p.spacing == 0.05) << p.spacing;
    EXPECT_GE(p.score, 0.0);
    EXPECT_LE(p.score, 1.0);
    EXPECT_TRUE(distinct.insert({std::lround(p.ln_pzge / 0.05), std::lround(p.ln_pzgne / 0.05)}).second)
        << "scored twice: " << p.ln_pzge << ", " << p.ln_pzgne;
    if (best == nullptr || p.score > best->score) best = &p;
  }
  bool chosen_on_surface = false;
  for (const TuningPoint& p : tuned->surface) {
    if (std::abs(std::exp(p.ln_pzge) - tuned->detector.pzge) < 1e-12 &&
        std::abs(std::exp(p.ln_pzgne) - tuned->detector.pzgne) < 1e-12) {
      chosen_on_surface = true;
      EXPECT_EQ(p.score, best->score) << "the chosen setting is not a best-scoring one";
    }
  }
  EXPECT_TRUE(chosen_on_surface);

  StatusOr<std::shared_ptr<const SiteModel>> model = SiteModel::Train(scans, options);
  ASSERT_TRUE(model.ok());
  const ModelInfo& info = (*model)->info();
  ASSERT_EQ(info.tuning_surface.size(), tuned->surface.size());
  EXPECT_DOUBLE_EQ(info.detector.pzge, tuned->detector.pzge);
  EXPECT_DOUBLE_EQ(info.detector.pzgne, tuned->detector.pzgne);
  EXPECT_EQ((*model)->place_locations().size(), info.places);
}

// A small site where only one user's scans hear an access point: a tuning fold that holds that user
// out keeps only silent scans, and cannot be trained. That fold is skipped (another draw of users
// takes its place), so the site still trains, and is still tuned.
TEST(TuningTest, AFoldWhoseKeptScansHearNoAccessPointIsSkipped) {
  testing::SyntheticSiteOptions o;
  o.buildings = 1;
  o.floors = 1;
  o.users = 3;
  o.locations_per_floor = 10;
  std::vector<LabelledScan> scans = testing::MakeSyntheticSite(o);
  for (LabelledScan& scan : scans) {
    if (scan.user_id != 0) scan.readings.clear();
  }
  int silent_first_folds = 0;
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    // The first tuning fold holds out a fifth of the scans, drawn by users with the split seed.
    const HeldOutSplit split = SplitByUserOrPhone(scans, 0.2, seed);
    bool kept_scans_hear_nothing = !split.held_out.empty();
    for (size_t i : split.train) kept_scans_hear_nothing = kept_scans_hear_nothing && scans[i].readings.empty();
    silent_first_folds += kept_scans_hear_nothing ? 1 : 0;

    TrainOptions options;
    options.threads = 1;
    options.split.seed = seed;
    StatusOr<std::shared_ptr<const SiteModel>> model = SiteModel::Train(scans, options);
    ASSERT_TRUE(model.ok()) << "seed " << seed << ": " << model.status().ToString();
    EXPECT_FALSE((*model)->info().tuning_surface.empty()) << "seed " << seed << ": the detector was not tuned";
  }
  EXPECT_GT(silent_first_folds, 0) << "no seed's first fold keeps only silent scans: the test shows nothing";
}

TEST(TuningTest, GivenDetectorLeavesNoSurface) {
  TrainOptions options;
  options.threads = 1;
  options.detector = DetectorParams{0.3, 0.01};
  StatusOr<std::shared_ptr<const SiteModel>> model = SiteModel::Train(Site(), options);
  ASSERT_TRUE(model.ok());
  EXPECT_TRUE((*model)->info().tuning_surface.empty());
}

// The new-place fit leaves a training floor out of a model and learns how far in fingerprint
// distance scans of an unmapped floor are: a site trained without one of its floors then tells that
// floor's scans, taken by a user it never saw, from the mapped floors' scans.
TEST(TuningTest, NewPlaceFitSeparatesAnUnmappedFloorsScans) {
  testing::SyntheticSiteOptions o;
  o.buildings = 1;
  o.floors = 3;
  o.users = 4;
  o.locations_per_floor = 30;
  const std::vector<LabelledScan> scans = testing::MakeSyntheticSite(o);
  const FloorId unmapped{0, 1};
  std::vector<LabelledScan> training, queries;
  for (const LabelledScan& s : scans) (s.user_id == 3 ? queries : training).push_back(s);
  training = WithoutFloor(training, unmapped);
  TrainOptions options;
  options.threads = 1;
  options.detector = DetectorParams{0.61, 0.003};
  StatusOr<std::shared_ptr<const SiteModel>> model = SiteModel::Train(training, options);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_GT((*model)->impl().answer.new_place_slope, 0.0) << "fitted on the training floors alone";
  std::vector<double> probability;
  std::vector<bool> on_unmapped;
  for (const LabelledScan& q : queries) {
    auto answer = (*model)->Localize(q.readings, LocalizeOptions{});
    ASSERT_TRUE(answer.ok()) << answer.status().ToString();
    probability.push_back(answer->new_place_probability);
    on_unmapped.push_back(q.location.building == unmapped.building && q.location.floor == unmapped.floor);
  }
  const std::optional<double> auc = RocAuc(probability, on_unmapped);
  ASSERT_TRUE(auc.has_value());
  EXPECT_GE(*auc, 0.9);
}

}  // namespace
}  // namespace fabloc
