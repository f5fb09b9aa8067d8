// The replay smoother (core/track_replay.h): on a noisy walk it lands nearer the walk than the
// answers it revises, its first scans included (which a forward pass cannot move); it never averages across a
// restart, a floor change or a teleport; scans without a time keep their answers, and answers
// without a radius weigh as the fallback noise.
#include "core/track_replay.h"

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace fabloc {
namespace {

constexpr int64_t kStart = 1'765'000'000'000;
constexpr int64_t kEvery = 5000;  // ms between scans, as WiFine's

// A walk along x at `speed` m/s from (x0, y0), one scan every kEvery ms, on one floor; the truth.
std::vector<Location> Walk(size_t scans, double x0, double y0, double speed, int32_t floor = 1) {
  std::vector<Location> truth;
  for (size_t k = 0; k < scans; ++k) {
    truth.push_back(Location{0, floor, x0 + speed * static_cast<double>(k) * kEvery / 1000.0, y0});
  }
  return truth;
}

// Answers around `truth`: each off by an independent N(0, sigma) per axis, with radius 1.5 sigma
// (about a 68 % radius in 2D), timestamps from `start`.
std::vector<ReplayedScan> Answers(const std::vector<Location>& truth, double sigma, uint32_t seed,
                                  int64_t start = kStart) {
  std::mt19937 random(seed);
  std::normal_distribution<double> off(0.0, sigma);
  std::vector<ReplayedScan> out;
  for (size_t k = 0; k < truth.size(); ++k) {
    Location answer = truth[k];
    answer.x += off(random);
    answer.y += off(random);
    out.push_back(ReplayedScan{answer, 1.5 * sigma, start + kEvery * static_cast<int64_t>(k), k == 0});
  }
  return out;
}

double MeanError(const std::vector<ReplayedScan>& scans, const std::vector<Location>& truth) {
  double sum = 0.0;
  for (size_t k = 0; k < scans.size(); ++k) {
    sum += std::hypot(scans[k].location.x - truth[k].x, scans[k].location.y - truth[k].y);
  }
  return sum / static_cast<double>(scans.size());
}

TEST(TrackReplayTest, AReplayedWalkLiesNearerTheWalkThanItsAnswers) {
  const std::vector<Location> truth = Walk(60, 10.0, 20.0, 1.2);
  std::vector<ReplayedScan> scans = Answers(truth, 3.0, 7);
  const double before = MeanError(scans, truth);
  ReplayTrack(&scans);
  const double after = MeanError(scans, truth);
  EXPECT_LT(after, 0.6 * before) << "answers " << before << " m, replayed " << after << " m";
  for (const ReplayedScan& s : scans) {
    EXPECT_EQ(s.location.building, 0);
    EXPECT_EQ(s.location.floor, 1);
  }
}

// The later scans matter: the first answers of a walk move too, which a forward pass cannot do.
TEST(TrackReplayTest, TheEarlyScansAreRevisedByTheLaterOnes) {
  const std::vector<Location> truth = Walk(40, 0.0, 0.0, 1.0);
  std::vector<ReplayedScan> scans = Answers(truth, 3.0, 11);
  const std::vector<ReplayedScan> answers = scans;
  ReplayTrack(&scans);
  EXPECT_NE(scans[0].location.x, answers[0].location.x);
  double first_five_before = 0.0, first_five_after = 0.0;
  for (size_t k = 0; k < 5; ++k) {
    first_five_before += std::hypot(answers[k].location.x - truth[k].x, answers[k].location.y - truth[k].y);
    first_five_after += std::hypot(scans[k].location.x - truth[k].x, scans[k].location.y - truth[k].y);
  }
  EXPECT_LT(first_five_after, first_five_before);
}

// Replaying scans that carry the restart, floor change or jump in between gives each piece exactly
// what replaying it alone gives.
void ExpectPiecesReplayedAlone(std::vector<ReplayedScan> first, std::vector<ReplayedScan> second) {
  std::vector<ReplayedScan> together = first;
  together.insert(together.end(), second.begin(), second.end());
  ReplayTrack(&together);
  ReplayTrack(&first);
  ReplayTrack(&second);
  for (size_t k = 0; k < first.size(); ++k) {
    EXPECT_EQ(together[k].location.x, first[k].location.x) << "scan " << k;
    EXPECT_EQ(together[k].location.y, first[k].location.y) << "scan " << k;
  }
  for (size_t k = 0; k < second.size(); ++k) {
    EXPECT_EQ(together[first.size() + k].location.x, second[k].location.x) << "scan " << first.size() + k;
    EXPECT_EQ(together[first.size() + k].location.y, second[k].location.y) << "scan " << first.size() + k;
  }
}

TEST(TrackReplayTest, ARestartEndsTheSegment) {
  const std::vector<ReplayedScan> first = Answers(Walk(20, 0.0, 0.0, 1.0), 2.0, 3);
  // The same place walked on from where the first piece ended, but the track restarted there.
  std::vector<ReplayedScan> second = Answers(Walk(20, 100.0, 0.0, 1.0), 2.0, 4, kStart + 20 * kEvery);
  ASSERT_TRUE(second[0].starts_track);
  ExpectPiecesReplayedAlone(first, second);
}

TEST(TrackReplayTest, AFloorChangeEndsTheSegment) {
  const std::vector<ReplayedScan> first = Answers(Walk(20, 0.0, 0.0, 1.0, 1), 2.0, 5);
  std::vector<ReplayedScan> second = Answers(Walk(20, 100.0, 0.0, 1.0, 2), 2.0, 6, kStart + 20 * kEvery);
  second[0].starts_track = false;
  ExpectPiecesReplayedAlone(first, second);
}

// A teleport the track did not restart at (a second phone under the same id): the answers after it
// are not pulled back towards the first walk, nor the ones before it forward.
TEST(TrackReplayTest, AJumpBeyondTheGateEndsTheSegment) {
  const std::vector<ReplayedScan> first = Answers(Walk(20, 0.0, 0.0, 1.0), 2.0, 8);
  std::vector<ReplayedScan> second = Answers(Walk(20, 400.0, 300.0, 1.0), 2.0, 9, kStart + 20 * kEvery);
  second[0].starts_track = false;
  ExpectPiecesReplayedAlone(first, second);
}

TEST(TrackReplayTest, ScansWithoutATimeKeepTheirAnswers) {
  const std::vector<Location> truth = Walk(30, 0.0, 0.0, 1.0);
  std::vector<ReplayedScan> scans = Answers(truth, 3.0, 12);
  scans[10].timestamp_ms = 0;
  const std::vector<ReplayedScan> answers = scans;
  ReplayTrack(&scans);
  EXPECT_EQ(scans[10].location.x, answers[10].location.x);
  EXPECT_EQ(scans[10].location.y, answers[10].location.y);
  EXPECT_NE(scans[5].location.x, answers[5].location.x) << "the scans before it are still replayed";
  EXPECT_NE(scans[15].location.x, answers[15].location.x) << "the scans after it are still replayed";
}

// A site whose radii were not calibrated answers with accuracy_m 0: its answers weigh as the
// fallback noise says, as answers of that radius would.
TEST(TrackReplayTest, AnswersWithoutARadiusWeighAsTheFallbackNoise) {
  const std::vector<Location> truth = Walk(30, 0.0, 0.0, 1.0);
  std::vector<ReplayedScan> without = Answers(truth, 3.0, 14);
  const ReplayParams params;
  std::vector<ReplayedScan> with = without;
  for (size_t k = 0; k < without.size(); ++k) {
    without[k].accuracy_m = 0.0;
    with[k].accuracy_m = params.noise_without_radius_m / params.noise_per_radius;
  }
  const std::vector<ReplayedScan> answers = without;
  ReplayTrack(&without, params);
  ReplayTrack(&with, params);
  for (size_t k = 0; k < without.size(); ++k) {
    EXPECT_NE(without[k].location.x, answers[k].location.x) << "scan " << k;
    EXPECT_DOUBLE_EQ(without[k].location.x, with[k].location.x) << "scan " << k;
    EXPECT_DOUBLE_EQ(without[k].location.y, with[k].location.y) << "scan " << k;
  }
}

TEST(TrackReplayTest, ATrackOfOneScanKeepsItsAnswer) {
  std::vector<ReplayedScan> scans = Answers(Walk(1, 3.0, 4.0, 1.0), 2.0, 13);
  const ReplayedScan answer = scans[0];
  ReplayTrack(&scans);
  EXPECT_EQ(scans[0].location.x, answer.location.x);
  EXPECT_EQ(scans[0].location.y, answer.location.y);
  std::vector<ReplayedScan> none;
  ReplayTrack(&none);
  EXPECT_TRUE(none.empty());
}

}  // namespace
}  // namespace fabloc
