// Tests of the accuracy radius (core/accuracy_calibration.h): the fit against hand-computed
// percentiles, and a model trained on a synthetic site whose radii cover about 68 % of the errors of
// users it never saw, wider where the readings are noisier: across sites, and within one site
// whose half is noisier, where the radius follows the nearest fingerprint distance.
#include "core/accuracy_calibration.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>
#include <utility>
#include <vector>

#include "core/site_model.h"
#include "core/site_model_impl.h"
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
  ASSERT_EQ(c.key_edges.size(), 3u);
  EXPECT_DOUBLE_EQ(c.key_edges[0], 49.5);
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

TEST(AccuracyCalibrationTest, TopBinScalesWithTheKeyPastItsMedian) {
  // Keys 0..199; errors equal to the key in the top bin (keys 150..199, median 175), 1 below.
  std::vector<std::pair<double, double>> samples;
  for (int i = 0; i < 200; ++i) samples.emplace_back(i, i >= 150 ? static_cast<double>(i) : 1.0);
  const AccuracyCalibration plain = AccuracyCalibration::Fit(samples, 4);
  const AccuracyCalibration scaled = AccuracyCalibration::Fit(samples, 4, true);
  EXPECT_EQ(plain.top_scale_key, 0.0);
  EXPECT_DOUBLE_EQ(scaled.top_scale_key, 175.0);
  EXPECT_TRUE(scaled.Valid());
  // The lower bins are alike; the top bin's errors over max(1, key / 175) are 150..175 and then 175:
  // their 68th percentile is 175.
  EXPECT_EQ(scaled.radius_m[0], plain.radius_m[0]);
  EXPECT_DOUBLE_EQ(scaled.radius_m[3], 175.0);
  EXPECT_DOUBLE_EQ(scaled.Radius(160.0), 175.0);
  EXPECT_DOUBLE_EQ(scaled.Radius(350.0), 350.0) << "past the median, in proportion to the key";
  EXPECT_DOUBLE_EQ(plain.Radius(350.0), plain.radius_m[3]) << "unscaled: the top bin's radius";
  // The fit still covers 68 % of the top bin's own errors.
  size_t covered = 0;
  for (int i = 150; i < 200; ++i) covered += samples[i].second <= scaled.Radius(samples[i].first);
  EXPECT_GE(covered, 34u);
  AccuracyCalibration bad = scaled;
  bad.top_scale_key = -1.0;
  EXPECT_FALSE(bad.Valid());
}

TEST(AccuracyCalibrationTest, RadiusNeverBelowTheFloor) {
  std::vector<std::pair<double, double>> exact(60, {0.0, 0.0});
  EXPECT_EQ(AccuracyCalibration::Fit(exact, 1).radius_m[0], AccuracyCalibration::kMinRadiusM);
}

struct Coverage {
  double share = 0.0;
  double mean_radius_m = 0.0;
};

// A one-building, two-floor synthetic site of five users with `noise_db` of RSSI noise.
testing::SyntheticSiteOptions CalibrationSite(double noise_db, int aps_per_floor, int locations_per_floor) {
  testing::SyntheticSiteOptions site;
  site.buildings = 1;
  site.floors = 2;
  site.aps_per_floor = aps_per_floor;
  site.locations_per_floor = locations_per_floor;
  site.scans_per_location = 5;
  site.users = 5;
  site.noise_db = noise_db;
  return site;
}

// The model trained on every user of `scans` but the last, whose scans go to `test`.
std::shared_ptr<const SiteModel> TrainWithoutLastUser(const std::vector<LabelledScan>& scans,
                                                      std::vector<LabelledScan>* test) {
  std::vector<LabelledScan> train;
  for (const LabelledScan& s : scans) (s.user_id == 4 ? *test : train).push_back(s);
  TrainOptions options;
  options.detector = DetectorParams{0.61, 0.003};
  options.threads = 1;
  auto model = SiteModel::Train(train, options);
  EXPECT_TRUE(model.ok()) << model.status().ToString();
  return model.ok() ? *model : nullptr;
}

// Trains on every user but the last of a synthetic site with `noise_db` of RSSI noise and measures
// how often the held-out user's posterior answers fall within their accuracy radius.
Coverage HeldOutCoverage(double noise_db) {
  std::vector<LabelledScan> test;
  auto model = TrainWithoutLastUser(testing::MakeSyntheticSite(CalibrationSite(noise_db, 10, 60)), &test);
  if (!model) return {};
  Coverage c;
  size_t covered = 0;
  for (const LabelledScan& s : test) {
    auto r = model->Localize(s.readings, LocalizeOptions());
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

// One half of a synthetic site (x above `kNoisyFromX`) reads with `extra_noise_db` more RSSI noise
// (shelving, a crowd): the same model answers both halves.
constexpr double kNoisyFromX = 30.0;
std::vector<LabelledScan> HalfNoisySite(double extra_noise_db) {
  std::vector<LabelledScan> scans = testing::MakeSyntheticSite(CalibrationSite(2.0, 12, 150));
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, extra_noise_db);
  for (LabelledScan& s : scans) {
    if (s.location.x <= kNoisyFromX) continue;
    for (Reading& r : s.readings) r.rssi_dbm = std::round(r.rssi_dbm + noise(rng));
  }
  return scans;
}

struct HalfCoverage {
  Coverage quiet, noisy;
};

// Trains on every user but the last of `scans`; the held-out user's coverage and mean radius in
// each half.
HalfCoverage HeldOutHalves(const std::vector<LabelledScan>& scans) {
  std::vector<LabelledScan> test;
  auto trained = TrainWithoutLastUser(scans, &test);
  if (!trained) return {};
  const AccuracyCalibration& by_nearest = trained->impl().answer.nearest_accuracy;
  EXPECT_GE(by_nearest.radius_m.size(), 2u);
  if (!by_nearest.radius_m.empty()) {
    EXPECT_GT(by_nearest.radius_m.back(), by_nearest.radius_m.front()) << "further from every place, wider";
  }
  const SiteModel& model = *trained;
  HalfCoverage h;
  size_t quiet = 0, noisy = 0;
  for (const LabelledScan& s : test) {
    auto r = model.Localize(s.readings, LocalizeOptions());
    EXPECT_TRUE(r.ok());
    if (!r.ok()) continue;
    const bool in_noisy = s.location.x > kNoisyFromX;
    Coverage& c = in_noisy ? h.noisy : h.quiet;
    (in_noisy ? noisy : quiet) += 1;
    c.share += std::hypot(r->location.x - s.location.x, r->location.y - s.location.y) <= r->accuracy_m;
    c.mean_radius_m += r->accuracy_m;
  }
  for (auto [c, n] : {std::pair{&h.quiet, quiet}, std::pair{&h.noisy, noisy}}) {
    EXPECT_GT(n, 50u);
    c->share /= static_cast<double>(n);
    c->mean_radius_m /= static_cast<double>(n);
  }
  return h;
}

TEST(AccuracyCalibrationTest, RadiusFollowsTheNearestFingerprintDistanceWithinASite) {
  const HalfCoverage h = HeldOutHalves(HalfNoisySite(8.0));
  // The unseen user's scans of the noisy half are further in fingerprint distance from every
  // place, so they take the wider radii, and both halves together are covered about 68 % of the
  // time (each half about so: one fold of held-out users calibrates the radii of a test site).
  EXPECT_GT(h.noisy.mean_radius_m, 2.0 * h.quiet.mean_radius_m);
  const double pooled = 0.5 * (h.quiet.share + h.noisy.share);
  EXPECT_GT(pooled, 0.6);
  EXPECT_LT(pooled, 0.76);
  for (double share : {h.quiet.share, h.noisy.share}) {
    EXPECT_GT(share, 0.5);
    EXPECT_LT(share, 0.86);
  }
}

}  // namespace
}  // namespace fabloc
