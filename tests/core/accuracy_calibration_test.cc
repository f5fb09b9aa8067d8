// Tests of the accuracy radius (core/accuracy_calibration.h): the fit against hand-computed
// percentiles, and a model trained on a synthetic site whose radii cover about 68 % of the errors of
// users it never saw, wider where the readings are noisier.
#include "core/accuracy_calibration.h"

#include <gtest/gtest.h>

#include <cmath>
#include <utility>
#include <vector>

#include "core/site_model.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

TEST(AccuracyCalibrationTest, OneBinIsThe68thPercentile) {
  std::vector<std::pair<double, double>> samples;
  for (int e = 1; e <= 100; ++e) samples.emplace_back(0.0, static_cast<double>(e));
  const AccuracyCalibration c = AccuracyCalibration::Fit(samples, 1);
  ASSERT_EQ(c.radius_m.size(), 1u);
  EXPECT_DOUBLE_EQ(c.radius_m[0], 68.0);
  EXPECT_DOUBLE_EQ(c.Radius(123.0), 68.0);
  EXPECT_TRUE(c.Valid());
}

TEST(AccuracyCalibrationTest, BinsFollowTheSpread) {
  // Spread s in 0..199; error = 10 s / 200 + (i % 10) / 10: the error grows with the spread.
  std::vector<std::pair<double, double>> samples;
  for (int i = 0; i < 200; ++i) samples.emplace_back(i, 10.0 * i / 200.0 + (i % 10) / 10.0);
  const AccuracyCalibration c = AccuracyCalibration::Fit(samples, 4);
  ASSERT_EQ(c.radius_m.size(), 4u) << "200 samples fill 4 bins of 50";
  ASSERT_EQ(c.spread_edges.size(), 3u);
  EXPECT_DOUBLE_EQ(c.spread_edges[0], 49.5);
  for (size_t b = 1; b < 4; ++b) EXPECT_GT(c.radius_m[b], c.radius_m[b - 1]);
  EXPECT_EQ(c.Radius(10.0), c.radius_m[0]);
  EXPECT_EQ(c.Radius(190.0), c.radius_m[3]);
  // Too few samples for 4 bins: as many as kMinPerBin allows, at least one.
  samples.resize(120);
  EXPECT_EQ(AccuracyCalibration::Fit(samples, 4).radius_m.size(), 2u);
  samples.resize(10);
  EXPECT_EQ(AccuracyCalibration::Fit(samples, 4).radius_m.size(), 1u);
  EXPECT_TRUE(AccuracyCalibration::Fit({}, 4).radius_m.empty());
  EXPECT_EQ(AccuracyCalibration().Radius(1.0), 0.0) << "not calibrated: unknown";
}

TEST(AccuracyCalibrationTest, RadiusNeverBelowTheFloor) {
  std::vector<std::pair<double, double>> exact(60, {0.0, 0.0});
  EXPECT_EQ(AccuracyCalibration::Fit(exact, 1).radius_m[0], AccuracyCalibration::kMinRadiusM);
}

struct Coverage {
  double share = 0.0;
  double mean_radius_m = 0.0;
};

// Trains on every user but the last of a synthetic site with `noise_db` of RSSI noise and measures
// how often the held-out user's posterior answers fall within their accuracy radius.
Coverage HeldOutCoverage(double noise_db) {
  testing::SyntheticSiteOptions site;
  site.buildings = 1;
  site.floors = 2;
  site.aps_per_floor = 10;
  site.locations_per_floor = 60;
  site.scans_per_location = 5;
  site.users = 5;
  site.noise_db = noise_db;
  std::vector<LabelledScan> train, test;
  for (const LabelledScan& s : testing::MakeSyntheticSite(site)) (s.user_id == 4 ? test : train).push_back(s);
  TrainOptions options;
  options.detector = DetectorParams{0.61, 0.003};
  options.threads = 1;
  auto model = SiteModel::Train(train, options);
  EXPECT_TRUE(model.ok()) << model.status().ToString();
  if (!model.ok()) return {};
  Coverage c;
  size_t covered = 0;
  for (const LabelledScan& s : test) {
    auto r = (*model)->Localize(s.readings, LocalizeOptions());
    EXPECT_TRUE(r.ok());
    EXPECT_GT(r->accuracy_m, 0.0);
    covered += std::hypot(r->location.x - s.location.x, r->location.y - s.location.y) <= r->accuracy_m;
    c.mean_radius_m += r->accuracy_m / static_cast<double>(test.size());
  }
  c.share = static_cast<double>(covered) / static_cast<double>(test.size());
  return c;
}

TEST(AccuracyCalibrationTest, RadiiCoverAbout68PercentOfUnseenUsersAndGrowWithNoise) {
  const Coverage quiet = HeldOutCoverage(2.0), noisy = HeldOutCoverage(8.0);
  EXPECT_GT(quiet.share, 0.55);
  EXPECT_LT(quiet.share, 0.82);
  EXPECT_GT(noisy.share, 0.55);
  EXPECT_LT(noisy.share, 0.82);
  EXPECT_GT(noisy.mean_radius_m, 1.3 * quiet.mean_radius_m) << "noisier readings, wider radii";
}

}  // namespace
}  // namespace fabloc
