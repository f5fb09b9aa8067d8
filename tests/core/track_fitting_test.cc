// Fitting the tracking filter again on a stored model (RefitTrackFilter): it must fit what training
// fitted, so that `fabloc eval --model M --refit-track` measures what a retrain would serve.
#include "core/track_fitting.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "core/csv_dataset.h"
#include "core/evaluation.h"
#include "core/site_model_impl.h"
#include "core/track_sequences.h"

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

// Walkers on a rectangular corridor loop (80 x 30 m) past 14 access points, one scan every 2 s at
// 1 m/s from a random start, each walking one way, with 5 dB of noise on every reading: walks whose
// single-scan errors a filter can smooth. `first_user` numbers the walkers; the same seed gives the
// same access points, so that walkers drawn with other seeds walk the same site. Each walker starts
// `stagger_s` after the one before, on a Unix clock from `clock0_s`.
std::vector<LabelledScan> CorridorWalks(int walkers, int first_user, uint64_t seed, int64_t stagger_s = 10'000,
                                        int64_t clock0_s = 1'765'000'000) {
  constexpr double kWidth = 80.0, kHeight = 30.0, kPerimeter = 2.0 * (kWidth + kHeight);
  std::mt19937_64 site(7);
  std::uniform_real_distribution<double> ap_x(0.0, kWidth), ap_y(0.0, kHeight);
  std::vector<std::pair<double, double>> aps;
  for (int a = 0; a < 14; ++a) aps.emplace_back(ap_x(site), ap_y(site));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> start(0.0, kPerimeter);
  std::normal_distribution<double> noise(0.0, 5.0);
  auto at = [&](double s) {
    s = std::fmod(std::fmod(s, kPerimeter) + kPerimeter, kPerimeter);
    if (s < kWidth) return std::make_pair(s, 0.0);
    if (s < kWidth + kHeight) return std::make_pair(kWidth, s - kWidth);
    if (s < 2.0 * kWidth + kHeight) return std::make_pair(kWidth - (s - kWidth - kHeight), kHeight);
    return std::make_pair(0.0, kHeight - (s - 2.0 * kWidth - kHeight));
  };
  std::vector<LabelledScan> scans;
  for (int w = 0; w < walkers; ++w) {
    const double s0 = start(rng), direction = w % 2 == 0 ? 1.0 : -1.0;
    for (int k = 0; k < 80; ++k) {
      const auto [x, y] = at(s0 + direction * 2.0 * k);
      LabelledScan scan;
      scan.location = Location{0, 0, x, y};
      scan.user_id = scan.phone_id = first_user + w;
      scan.timestamp = clock0_s + stagger_s * w + 2 * k;
      for (size_t a = 0; a < aps.size(); ++a) {
        const double d = std::hypot(aps[a].first - x, aps[a].second - y) + 1.0;
        const double rssi = -35.0 - 30.0 * std::log10(d) + noise(rng);
        if (rssi > -95.0) scan.readings.push_back({"ap-" + std::to_string(a), std::round(rssi)});
      }
      scans.push_back(std::move(scan));
    }
  }
  return scans;
}

// Each scan of `scans`, cut into tracks (one per phone and user), with its tracked answer; false
// (with a test failure) when a scan could not be answered.
template <typename Visit>
bool ForEachTrackedAnswer(const SiteModel& model, const std::vector<LabelledScan>& scans, Visit visit) {
  for (const std::vector<size_t>& track : SplitIntoTracks(scans)) {
    TrackState state;
    for (size_t k = 0; k < track.size(); ++k) {
      const LabelledScan& scan = scans[track[k]];
      const double elapsed = k == 0 ? 0.0 : static_cast<double>(scan.timestamp - scans[track[k - 1]].timestamp);
      auto answer = LocalizeTracked(model, scan.readings, LocalizeOptions(), state, elapsed, scan.timestamp * 1000);
      EXPECT_TRUE(answer.ok()) << answer.status().ToString();
      if (!answer.ok()) return false;
      state = answer->state;
      visit(scan, k, *answer);
    }
  }
  return true;
}

// The share of `model`'s answers over the walks in `scans` (one track per user) within their
// accuracy_m, over the answers of tracks going on (not restarted); `answers` receives how many.
double TrackedCoverage(const SiteModel& model, const std::vector<LabelledScan>& scans, size_t* answers) {
  size_t covered = 0;
  *answers = 0;
  auto count = [&](const LabelledScan& scan, size_t k, const TrackedAnswer& answer) {
    if (k == 0 || answer.motion_reset) return;
    const Location& a = answer.result.location;
    ++*answers;
    covered += std::hypot(a.x - scan.location.x, a.y - scan.location.y) <= answer.result.accuracy_m;
  };
  if (!ForEachTrackedAnswer(model, scans, count)) return 0.0;
  return *answers > 0 ? static_cast<double>(covered) / static_cast<double>(*answers) : 0.0;
}

// The tracked answers' radii are calibrated on the held-out folds' tracked answers: on walks the
// model never saw, about 68 % of the tracked answers fall within their accuracy_m, and closer to it
// on the whole than with the single-scan spread radii the tracked answers had before. Four sites'
// worth of walkers (each a training and a test draw), as one draw's coverage varies by a few points.
TEST(FitTrackParamsTest, TrackedRadiiCoverTwoThirdsOfUnseenWalks) {
  double off_new = 0.0, off_before = 0.0;
  for (uint64_t draw = 0; draw < 4; ++draw) {
    // Clocks from the walks' own start, not Unix times: the fit then holds the filter to no
    // replay of walkers taking turns (the next test's subject), only to each walker's own walk.
    const std::vector<LabelledScan> train = CorridorWalks(12, 0, 2 * draw + 1, 10'000, /*clock0_s=*/1'000);
    const std::vector<LabelledScan> test = CorridorWalks(12, 100, 2 * draw + 2, 10'000, /*clock0_s=*/1'000);
    auto model = SiteModel::Train(train, FixedDetector());
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    const TrackParams& params = (*model)->impl().track;
    ASSERT_TRUE(params.enabled) << "draw " << draw << ": the fit turned the filter off, nothing to calibrate";
    ASSERT_TRUE(params.accuracy.calibrated()) << "draw " << draw;
    size_t answers = 0;
    const double coverage = TrackedCoverage(**model, test, &answers);
    ASSERT_GE(answers, 500u) << "draw " << draw;
    EXPECT_NEAR(coverage, AccuracyCalibration::kCoverage, 0.08) << "draw " << draw;

    auto single_radii = std::make_shared<SiteModel::Impl>((*model)->impl());
    single_radii->track.accuracy = AccuracyCalibration();
    const double before = TrackedCoverage(SiteModel(single_radii), test, &answers);
    off_new += std::abs(coverage - AccuracyCalibration::kCoverage);
    off_before += std::abs(before - AccuracyCalibration::kCoverage);
  }
  EXPECT_LT(off_new, 0.5 * off_before) << "mean distance from 0.68: " << off_new / 4 << " against " << off_before / 4;
}

// Mean 2D error of `model` over `scans` as one sequence in time order (every scan's phone and user
// the same, as in a log keyed by a phone id that several walkers shared), tracked and alone.
std::pair<double, double> MixedSequenceErrors(const SiteModel& model, std::vector<LabelledScan> scans) {
  for (LabelledScan& s : scans) s.user_id = s.phone_id = 0;
  MetricsAccumulator tracked, single;
  auto add = [&](const LabelledScan& scan, size_t, const TrackedAnswer& answer) {
    auto alone = model.Localize(scan.readings, LocalizeOptions());
    EXPECT_TRUE(alone.ok()) << alone.status().ToString();
    tracked.Add(scan.location, answer.result.location);
    single.Add(scan.location, alone.ok() ? alone->location : Location());
  };
  if (!ForEachTrackedAnswer(model, scans, add)) return {0.0, 0.0};
  return {tracked.Finish().mean_error_m, single.Finish().mean_error_m};
}

// Walkers who walk at the same time, on Unix clocks: the fit replays its held-out walkers' scans
// as one sequence too (a log keyed by a phone id they shared would mix them), and keeps only a
// filter that does no worse than single scans there. On walkers it never saw, mixed the same way,
// the tracked answers are then within the 2 % of the single scans'. Relative clocks (each
// walk's own, from 0) say nothing of which walks overlapped: there is no such sequence.
TEST(FitTrackParamsTest, AChosenFilterDoesNoWorseWhereWalkersAtTheSameTimeShareOneSequence) {
  double tracked_sum = 0.0, single_sum = 0.0;
  for (uint64_t draw = 0; draw < 3; ++draw) {
    const std::vector<LabelledScan> train = CorridorWalks(12, 0, 2 * draw + 1, /*stagger_s=*/0);
    auto fit = FitTrackParams(train, FixedDetector(), *FixedDetector().detector, AnswerOptions());
    ASSERT_TRUE(fit.ok()) << fit.status().ToString();
    ASSERT_TRUE(fit->fitted);
    EXPECT_GT(fit->interleaved_steps, fit->held_out_steps / 2) << "draw " << draw;
    EXPECT_LE(fit->interleaved_worst_ratio, 1.0) << "draw " << draw;
    auto model = SiteModel::Train(train, FixedDetector());
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    const auto [tracked, single] = MixedSequenceErrors(**model, CorridorWalks(6, 100, 2 * draw + 2, 0));
    EXPECT_LE(tracked, 1.02 * single) << "draw " << draw;
    tracked_sum += tracked;
    single_sum += single;
  }
  EXPECT_LE(tracked_sum, single_sum) << "over the three draws";
  auto relative = FitTrackParams(CorridorWalks(12, 0, 1, 0, /*clock0_s=*/0), FixedDetector(), *FixedDetector().detector,
                                 AnswerOptions());
  ASSERT_TRUE(relative.ok()) << relative.status().ToString();
  EXPECT_EQ(relative->interleaved_steps, 0u);
}

}  // namespace
}  // namespace fabloc
