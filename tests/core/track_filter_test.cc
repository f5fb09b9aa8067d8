// The tracking filter on synthetic tracks: a walk it makes more accurate, a teleport it restarts
// at, and the switch that turns it off.
#include "core/track_filter.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace fabloc {
namespace {

// Places every metre along a 200 m corridor on floor 0, and the same corridor on floor 1.
std::vector<Location> Corridor() {
  std::vector<Location> places;
  for (int floor = 0; floor < 2; ++floor) {
    for (int x = 0; x <= 200; ++x) places.push_back(Location{0, floor, static_cast<double>(x), 0.0});
  }
  return places;
}

// Evidence of a scan taken at `truth` whose fingerprint looks like it came from `seen` (x metres
// along floor `floor`): the places near `seen` weigh most.
std::vector<PlaceEvidence> EvidenceAround(const std::vector<Location>& places, double seen, int floor) {
  std::vector<PlaceEvidence> evidence;
  for (uint32_t p = 0; p < places.size(); ++p) {
    const double d = places[p].x - seen;
    const double lw = -d * d / (2.0 * 4.0 * 4.0) - (places[p].floor == floor ? 0.0 : 6.0);
    evidence.push_back(PlaceEvidence{p, lw});
  }
  std::sort(evidence.begin(), evidence.end(), [](const PlaceEvidence& a, const PlaceEvidence& b) {
    return a.log_weight > b.log_weight || (a.log_weight == b.log_weight && a.place < b.place);
  });
  evidence.resize(64);
  return evidence;
}

// The single-scan answer to that evidence: its heaviest place.
LocalizeResult SingleAnswer(const std::vector<Location>& places, const std::vector<PlaceEvidence>& evidence) {
  LocalizeResult r;
  r.location = places[evidence.front().place];
  return r;
}

TrackParams WalkParams() {
  TrackParams p;
  p.speed_mps = 1.5;
  p.min_sigma_m = 3.0;
  p.evidence_scale = 0.3;  // the evidence's 4 m spread over the scans' 7 m noise
  p.mix = 0.05;
  p.reset_support = 0.01;
  return p;
}

struct WalkErrors {
  double single_m = 0.0, tracked_m = 0.0;
  int restarts = 0;
};

// How a walk's scans err: every other scan (from the first) is a sure one, the rest doubtful; each
// is off by its kind's sd and carries its kind's accuracy radius (0: none).
struct ScanNoise {
  uint64_t seed = 3;
  double sure_sd_m = 7.0, doubtful_sd_m = 7.0;
  double sure_radius_m = 0.0, doubtful_radius_m = 0.0;
};

// A walk at 1 m/s along the corridor with a scan every 2 s, its fingerprints off as `noise` says.
WalkErrors Walk(const TrackParams& params, const ScanNoise& noise) {
  const std::vector<Location> places = Corridor();
  std::mt19937_64 rng(noise.seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  TrackState state;
  WalkErrors errors;
  int steps = 0;
  for (double t = 0.0; t < 150.0; t += 2.0) {
    const double truth = 20.0 + 1.0 * t;
    const bool sure = steps % 2 == 0;
    const double seen = std::clamp(truth + unit(rng) * (sure ? noise.sure_sd_m : noise.doubtful_sd_m), 0.0, 200.0);
    const std::vector<PlaceEvidence> evidence = EvidenceAround(places, seen, 0);
    LocalizeResult answer = SingleAnswer(places, evidence);
    answer.accuracy_m = sure ? noise.sure_radius_m : noise.doubtful_radius_m;
    errors.single_m += std::abs(answer.location.x - truth);
    TrackState next;
    errors.restarts += AdvanceTrack(places, evidence, state, steps == 0 ? 0.0 : 2.0,
                                    static_cast<int64_t>(t * 1000), params, 4, &answer, &next);
    EXPECT_EQ(answer.location.floor, 0);
    EXPECT_LE(next.places.size(), kMaxTrackPlaces);
    errors.tracked_m += std::abs(answer.location.x - truth);
    state = next;
    ++steps;
  }
  errors.single_m /= steps;
  errors.tracked_m /= steps;
  return errors;
}

// Every scan off by 7 m (sd), without a radius.
WalkErrors NoisyWalk(const TrackParams& params) { return Walk(params, ScanNoise()); }

TEST(TrackFilterTest, FilteringANoisyWalkLowersItsError) {
  const WalkErrors e = NoisyWalk(WalkParams());
  // A walk, however noisy its scans, is not motion beyond walking speed.
  EXPECT_LE(e.restarts, 2);
  EXPECT_LT(e.tracked_m, 0.7 * e.single_m) << "single " << e.single_m << " m, tracked " << e.tracked_m;
}

// Where a phone that stands still ends up after `scans` identical scans, elapsed 0 s apart (as
// UJIIndoorLoc's users scanned each reference point about ten times): the evidence peaks at 50 m
// with a shoulder at 53-57 m.
double StandingStillAnswer(int scans, double* heaviest_weight) {
  const std::vector<Location> places = Corridor();
  std::vector<PlaceEvidence> evidence = EvidenceAround(places, 50.0, 0);
  for (PlaceEvidence& e : evidence) {
    if (places[e.place].floor == 0 && places[e.place].x >= 53.0 && places[e.place].x <= 57.0) e.log_weight += 1.5;
  }
  std::sort(evidence.begin(), evidence.end(), [](const PlaceEvidence& a, const PlaceEvidence& b) {
    return a.log_weight > b.log_weight || (a.log_weight == b.log_weight && a.place < b.place);
  });
  // No spread at no elapsed time: nothing but the filter's memory bounds how often the scan counts.
  TrackParams params = WalkParams();
  params.min_sigma_m = 0.01;
  TrackState state;
  LocalizeResult answer;
  for (int k = 0; k < scans; ++k) {
    answer = SingleAnswer(places, evidence);
    TrackState next;
    AdvanceTrack(places, evidence, state, 0.0, 1000, params, 8, &answer, &next);
    state = next;
  }
  *heaviest_weight = state.places.front().weight;
  return answer.location.x;
}

// The same scan's evidence, repeated, is not new evidence: the filter's memory fades, so that the
// posterior settles after a few repeats instead of collapsing, scan after scan, onto its heaviest
// place (which moved the tracked answer ever further from the scan's own).
TEST(TrackFilterTest, RepeatedScansOfOneSpotSettleInsteadOfCollapsing) {
  double weight_8 = 0.0, weight_40 = 0.0;
  const double after_8 = StandingStillAnswer(8, &weight_8);
  const double after_40 = StandingStillAnswer(40, &weight_40);
  EXPECT_NEAR(after_40, after_8, 0.01);
  EXPECT_NEAR(weight_40, weight_8, 0.001);
  EXPECT_LT(weight_40, 0.5);
}

TEST(TrackFilterTest, SmoothingTheWalkLowersItsErrorFurther) {
  TrackParams smooth = WalkParams();
  smooth.smooth = true;
  smooth.accel_sigma = 0.3;
  smooth.measurement_sigma_m = 5.0;
  smooth.gate = 4.0;
  const WalkErrors places_only = NoisyWalk(WalkParams());
  const WalkErrors e = NoisyWalk(smooth);
  EXPECT_LE(e.restarts, 2);
  EXPECT_LT(e.tracked_m, places_only.tracked_m) << "single " << e.single_m << " m";
  EXPECT_LT(e.tracked_m, 0.65 * e.single_m) << "single " << e.single_m << " m, tracked " << e.tracked_m;
}

TEST(TrackFilterTest, TheSmootherRestartsAtAJumpItsGateRefuses) {
  const std::vector<Location> places = Corridor();
  TrackParams params = WalkParams();
  params.smooth = true;
  params.mix = 1.0;  // the smoother alone decides
  params.reset_support = 0.0;
  TrackState state;
  for (int k = 0; k < 5; ++k) {
    const std::vector<PlaceEvidence> evidence = EvidenceAround(places, 30.0 + k, 0);
    LocalizeResult answer = SingleAnswer(places, evidence);
    TrackState next;
    ASSERT_FALSE(AdvanceTrack(places, evidence, state, 2.0, 2000 * k, params, 4, &answer, &next));
    EXPECT_TRUE(next.has_motion);
    state = next;
  }
  const std::vector<PlaceEvidence> far = EvidenceAround(places, 120.0, 0);
  const LocalizeResult single = SingleAnswer(places, far);
  LocalizeResult answer = single;
  TrackState next;
  EXPECT_TRUE(AdvanceTrack(places, far, state, 2.0, 10000, params, 4, &answer, &next));
  EXPECT_EQ(answer.location.x, single.location.x);
  EXPECT_EQ(next.motion.x, single.location.x);
}

TEST(TrackFilterTest, ATeleportRestartsTheTrackAtTheScan) {
  const std::vector<Location> places = Corridor();
  TrackState state;
  for (int k = 0; k < 5; ++k) {
    std::vector<PlaceEvidence> evidence = EvidenceAround(places, 30.0 + k, 0);
    LocalizeResult answer = SingleAnswer(places, evidence);
    TrackState next;
    ASSERT_FALSE(AdvanceTrack(places, evidence, state, 2.0, 2000 * k, WalkParams(), 4, &answer, &next));
    state = next;
  }
  // 140 m in 2 s: no walk explains it.
  const std::vector<PlaceEvidence> far = EvidenceAround(places, 170.0, 1);
  const LocalizeResult single = SingleAnswer(places, far);
  LocalizeResult answer = single;
  TrackState next;
  EXPECT_TRUE(AdvanceTrack(places, far, state, 2.0, 10000, WalkParams(), 4, &answer, &next));
  EXPECT_EQ(answer.location.x, single.location.x);
  EXPECT_EQ(answer.location.floor, 1);
  // The track goes on from there: the next nearby scan is not a restart.
  state = next;
  const std::vector<PlaceEvidence> near = EvidenceAround(places, 171.0, 1);
  answer = SingleAnswer(places, near);
  EXPECT_FALSE(AdvanceTrack(places, near, state, 2.0, 12000, WalkParams(), 4, &answer, &next));
  EXPECT_NEAR(answer.location.x, 170.5, 2.0);
}

// A walk along the corridor whose scans' own answers stray across it (3 m sd) as well as along it,
// each tracked answer the scan's own position (single share 1) moved onto a walked network along
// the corridor: returns the mean 2D error, single-scan and tracked.
std::pair<double, double> WalkBesideACorridor(double network_share) {
  const std::vector<Location> places = Corridor();
  const WalkedNetwork network =
      WalkedNetwork::FromPolylines({Location{0, 0, 0.0, 0.0}, Location{0, 0, 200.0, 0.0}}, {0}).value();
  TrackParams params = WalkParams();
  params.single_share = 1.0;
  params.network_share = network_share;
  params.network_gate_m = 8.0;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> unit(0.0, 1.0);
  TrackState state;
  double single = 0.0, tracked = 0.0;
  int steps = 0;
  for (double t = 0.0; t < 100.0; t += 2.0, ++steps) {
    const double truth = 20.0 + t;
    const std::vector<PlaceEvidence> evidence = EvidenceAround(places, truth + 2.0 * unit(rng), 0);
    LocalizeResult answer = SingleAnswer(places, evidence);
    answer.location.y = 3.0 * unit(rng);
    single += std::hypot(answer.location.x - truth, answer.location.y);
    TrackState next;
    AdvanceTrack(places, evidence, state, steps == 0 ? 0.0 : 2.0, static_cast<int64_t>(t * 1000), params, 4, &answer,
                 &next, nullptr, nullptr, nullptr, &network);
    tracked += std::hypot(answer.location.x - truth, answer.location.y);
    state = next;
  }
  return {single / steps, tracked / steps};
}

TEST(TrackFilterTest, MatchingOntoTheWalkedNetworkTakesTheErrorAcrossTheCorridor) {
  const auto [single, unmatched] = WalkBesideACorridor(0.0);
  const auto [same_single, matched] = WalkBesideACorridor(1.0);
  EXPECT_EQ(single, same_single);
  EXPECT_NEAR(unmatched, single, 1e-9) << "share 1 answers the scan's own position";
  EXPECT_LT(matched, 0.8 * unmatched);
  const auto [half_single, half] = WalkBesideACorridor(0.5);
  EXPECT_LT(matched, half);
  EXPECT_LT(half, unmatched);
}

TEST(TrackFilterTest, ATeleportRestartsAtTheScansOwnAnswerOffTheWalkedNetwork) {
  const std::vector<Location> places = Corridor();
  const WalkedNetwork network = WalkedNetwork::FromPolylines(
      {Location{0, 0, 0.0, 0.0}, Location{0, 0, 200.0, 0.0}, Location{0, 1, 0.0, 0.0}, Location{0, 1, 200.0, 0.0}},
      {0, 2}).value();
  TrackParams params = WalkParams();
  params.network_share = 1.0;
  params.network_gate_m = 8.0;
  TrackState state;
  for (int k = 0; k < 5; ++k) {
    const std::vector<PlaceEvidence> evidence = EvidenceAround(places, 30.0 + k, 0);
    LocalizeResult answer = SingleAnswer(places, evidence);
    answer.location.y = 2.0;
    const LocalizeResult single = answer;
    TrackState next;
    ASSERT_FALSE(AdvanceTrack(places, evidence, state, 2.0, 2000 * k, params, 4, &answer, &next, nullptr, nullptr,
                              nullptr, &network));
    if (k == 0) {
      EXPECT_EQ(answer.location.y, single.location.y) << "a fresh track answers the scan alone";
    } else {
      EXPECT_EQ(answer.location.y, 0.0) << "a continuing one is on the network";
    }
    state = next;
  }
  // 140 m in 2 s: the track restarts at the scan's own answer, which stays where the scan put it.
  const std::vector<PlaceEvidence> far = EvidenceAround(places, 170.0, 1);
  LocalizeResult single = SingleAnswer(places, far);
  single.location.y = 2.0;
  LocalizeResult answer = single;
  TrackState next;
  EXPECT_TRUE(AdvanceTrack(places, far, state, 2.0, 10000, params, 4, &answer, &next, nullptr, nullptr, nullptr,
                           &network));
  EXPECT_EQ(answer.location.x, single.location.x);
  EXPECT_EQ(answer.location.y, single.location.y);
  EXPECT_EQ(answer.location.floor, 1);
}

TEST(TrackFilterTest, AStepWithinWalkingReachIsNotARestart) {
  const std::vector<Location> places = Corridor();
  TrackState state;
  LocalizeResult answer = SingleAnswer(places, EvidenceAround(places, 50.0, 0));
  AdvanceTrack(places, EvidenceAround(places, 50.0, 0), state, 0.0, 0, WalkParams(), 4, &answer, &state);
  // 10 m in 10 s.
  answer = SingleAnswer(places, EvidenceAround(places, 60.0, 0));
  TrackState next;
  EXPECT_FALSE(AdvanceTrack(places, EvidenceAround(places, 60.0, 0), state, 10.0, 10000, WalkParams(), 4, &answer,
                            &next));
}

TEST(TrackFilterTest, TheFilterOffAnswersEveryScanAlone) {
  const std::vector<Location> places = Corridor();
  TrackParams off = WalkParams();
  off.enabled = false;
  TrackState state;
  for (int k = 0; k < 6; ++k) {
    const std::vector<PlaceEvidence> evidence = EvidenceAround(places, 40.0 + 3.0 * (k % 2), 0);
    const LocalizeResult single = SingleAnswer(places, evidence);
    LocalizeResult answer = single;
    TrackState next;
    EXPECT_FALSE(AdvanceTrack(places, evidence, state, 2.0, 2000 * k, off, 4, &answer, &next));
    EXPECT_EQ(answer.location.x, single.location.x);
    EXPECT_FALSE(next.empty());  // the track is still carried, so turning it on later continues it
    state = next;
  }
}

// Five scans walking floor 0, into `state`.
TrackState WalkOnFloorZero(const std::vector<Location>& places) {
  TrackState state;
  for (int k = 0; k < 5; ++k) {
    const std::vector<PlaceEvidence> evidence = EvidenceAround(places, 30.0 + k, 0);
    LocalizeResult answer = SingleAnswer(places, evidence);
    TrackState next;
    EXPECT_FALSE(AdvanceTrack(places, evidence, state, 2.0, 2000 * k, WalkParams(), 4, &answer, &next));
    state = next;
  }
  return state;
}

TEST(TrackFilterTest, AScanSureOfItsFloorKeepsItAndAnUnsureOneFollowsTheTrack) {
  const std::vector<Location> places = Corridor();
  const TrackState state = WalkOnFloorZero(places);
  // Out of a lift: the next scan hears floor 1, at the same place along the corridor.
  const std::vector<PlaceEvidence> upstairs = EvidenceAround(places, 35.0, 1);
  LocalizeResult sure = SingleAnswer(places, upstairs);
  sure.confidence = 0.9;
  LocalizeResult unsure = sure;
  unsure.confidence = 0.3;
  TrackState next;
  ASSERT_FALSE(AdvanceTrack(places, upstairs, state, 2.0, 10000, WalkParams(), 4, &sure, &next));
  EXPECT_EQ(sure.location.floor, 1);
  EXPECT_NEAR(sure.location.x, 35.0, 2.0);
  ASSERT_FALSE(AdvanceTrack(places, upstairs, state, 2.0, 10000, WalkParams(), 4, &unsure, &next));
  EXPECT_EQ(unsure.location.floor, 0);  // the floor penalty outweighs a scan this unsure
}

TEST(TrackFilterTest, AFloorTheKnnVoteChoseKeepsTheScansAnswer) {
  const std::vector<Location> places = Corridor();
  const TrackState state = WalkOnFloorZero(places);
  // FAB-MAP's evidence stays on floor 0, but the raw-RSSI kNN vote moved the answer to floor 1.
  const std::vector<PlaceEvidence> evidence = EvidenceAround(places, 36.0, 0);
  LocalizeResult voted;
  voted.location = Location{0, 1, 37.5, 0.0};
  voted.confidence = 0.3;
  voted.accuracy_m = 4.0;
  voted.floor_from_knn_vote = true;
  LocalizeResult plain = voted;
  plain.floor_from_knn_vote = false;
  TrackState next;
  ASSERT_FALSE(AdvanceTrack(places, evidence, state, 2.0, 10000, WalkParams(), 4, &voted, &next));
  EXPECT_EQ(voted.location.floor, 1);
  EXPECT_EQ(voted.location.x, 37.5);
  EXPECT_EQ(voted.accuracy_m, 4.0);
  EXPECT_FALSE(next.empty());  // the track goes on from the scan's evidence
  ASSERT_FALSE(AdvanceTrack(places, evidence, state, 2.0, 10000, WalkParams(), 4, &plain, &next));
  EXPECT_EQ(plain.location.floor, 0);  // without the vote, the track decides this unsure scan's floor
}

TEST(TrackFilterTest, TrackedAccuracyIsTheCalibratedRadiusOfTheAveragedPlaces) {
  const std::vector<Location> places = Corridor();
  const TrackState state = WalkOnFloorZero(places);
  AccuracyCalibration calibration;
  calibration.key_edges = {3.0};
  calibration.radius_m = {2.5, 9.0};
  const std::vector<PlaceEvidence> evidence = EvidenceAround(places, 35.0, 0);
  // Averaging 4 places a metre apart: a spread near 1 m, the first bin's radius.
  LocalizeResult tight = SingleAnswer(places, evidence);
  tight.accuracy_m = 42.0;
  TrackState next;
  ASSERT_FALSE(AdvanceTrack(places, evidence, state, 2.0, 10000, WalkParams(), 4, &tight, &next, &calibration));
  EXPECT_EQ(tight.accuracy_m, 2.5);
  // Averaging 40 of them: a spread of several metres, the second bin's.
  LocalizeResult broad = SingleAnswer(places, evidence);
  ASSERT_FALSE(AdvanceTrack(places, evidence, state, 2.0, 10000, WalkParams(), 40, &broad, &next, &calibration));
  EXPECT_EQ(broad.accuracy_m, 9.0);
  // A fresh track answers the scan alone, its own radius included.
  LocalizeResult fresh = SingleAnswer(places, evidence);
  fresh.accuracy_m = 42.0;
  AdvanceTrack(places, evidence, TrackState(), 0.0, 0, WalkParams(), 4, &fresh, &next, &calibration);
  EXPECT_EQ(fresh.accuracy_m, 42.0);
}

// Radii the fit calibrated on tracked answers (TrackParams::accuracy) take the place of the site's
// single-scan ones, at the same position, and the spread they were looked up by is reported; an
// answer that keeps the scan's own radius reports none.
TEST(TrackFilterTest, TheFilterOwnRadiiTakeThePlaceOfTheSingleScanOnes) {
  const std::vector<Location> places = Corridor();
  const TrackState state = WalkOnFloorZero(places);
  AccuracyCalibration single;
  single.key_edges = {3.0};
  single.radius_m = {2.5, 9.0};
  TrackParams own = WalkParams();
  own.accuracy.key_edges = {3.0};
  own.accuracy.radius_m = {4.0, 12.0};
  const std::vector<PlaceEvidence> evidence = EvidenceAround(places, 35.0, 0);
  LocalizeResult by_single = SingleAnswer(places, evidence), by_own = by_single;
  TrackState next;
  double spread_single = -2.0, spread_own = -2.0;
  ASSERT_FALSE(AdvanceTrack(places, evidence, state, 2.0, 10000, WalkParams(), 4, &by_single, &next, &single,
                            nullptr, &spread_single));
  ASSERT_FALSE(
      AdvanceTrack(places, evidence, state, 2.0, 10000, own, 4, &by_own, &next, &single, nullptr, &spread_own));
  EXPECT_EQ(by_single.accuracy_m, 2.5);
  EXPECT_EQ(by_own.accuracy_m, 4.0);
  EXPECT_EQ(by_own.location.x, by_single.location.x);
  EXPECT_EQ(by_own.location.y, by_single.location.y);
  EXPECT_GT(spread_own, 0.0);
  EXPECT_LT(spread_own, 3.0);
  EXPECT_EQ(spread_own, spread_single);
  // A fresh track's answer is the scan's own, radius included.
  LocalizeResult fresh = SingleAnswer(places, evidence);
  fresh.accuracy_m = 42.0;
  AdvanceTrack(places, evidence, TrackState(), 0.0, 0, own, 4, &fresh, &next, &single, nullptr, &spread_own);
  EXPECT_EQ(fresh.accuracy_m, 42.0);
  EXPECT_EQ(spread_own, -1.0);
  // A track parameter set whose radii are malformed is refused.
  own.accuracy.radius_m = {4.0};
  EXPECT_FALSE(own.Validate().ok());
}

// A walk whose place evidence trails the walker by 3 m (the fingerprint of where the scan's
// readings were gathered) while the scan's own answer, placed by more than the evidence (the kNN
// share of a real answer), is unbiased but noisier. Returns the tracked mean error with `share`.
double TrailingWalkError(double share, int single_floor, double* single_error) {
  const std::vector<Location> places = Corridor();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 5.0), answer_noise(0.0, 8.0);
  TrackParams params = WalkParams();
  params.single_share = share;
  TrackState state;
  double tracked = 0.0, single = 0.0;
  int steps = 0;
  for (double t = 0.0; t < 150.0; t += 2.0, ++steps) {
    const double truth = 20.0 + 1.0 * t;
    const std::vector<PlaceEvidence> evidence = EvidenceAround(places, truth - 3.0 + noise(rng), 0);
    LocalizeResult answer;
    answer.location = Location{0, single_floor, std::clamp(truth + answer_noise(rng), 0.0, 200.0), 0.0};
    answer.confidence = 0.2;  // unsure of its floor: the track's floor 0 stands
    single += std::abs(answer.location.x - truth);
    TrackState next;
    AdvanceTrack(places, evidence, state, steps == 0 ? 0.0 : 2.0, static_cast<int64_t>(t * 1000), params, 4,
                 &answer, &next);
    if (steps > 0) {
      EXPECT_EQ(answer.location.floor, 0) << "at " << t << " s";
    }
    tracked += std::abs(answer.location.x - truth);
    state = next;
  }
  if (single_error != nullptr) *single_error = single / steps;
  return tracked / steps;
}

TEST(TrackFilterTest, ASingleScanShareCorrectsAFilterThatTrailsTheWalk) {
  double single = 0.0;
  const double filter_alone = TrailingWalkError(0.0, 0, &single);
  const double blended = TrailingWalkError(0.5, 0, nullptr);
  EXPECT_LT(blended, 0.8 * filter_alone) << "single " << single << " m";
  EXPECT_LT(blended, single) << "filter alone " << filter_alone << " m";
}

TEST(TrackFilterTest, TheSingleScanShareLeavesAnAnswerOnAnotherFloorAndAFreshTrackAlone) {
  // The scans' answers are on floor 1 while the track stays on floor 0: nothing to blend with.
  EXPECT_EQ(TrailingWalkError(0.5, 1, nullptr), TrailingWalkError(0.0, 1, nullptr));
  // A fresh track answers the scan's own answer, share or not.
  const std::vector<Location> places = Corridor();
  const std::vector<PlaceEvidence> evidence = EvidenceAround(places, 50.0, 0);
  TrackParams params = WalkParams();
  params.single_share = 0.5;
  LocalizeResult answer;
  answer.location = Location{0, 0, 57.0, 0.0};
  TrackState next;
  EXPECT_FALSE(AdvanceTrack(places, evidence, TrackState(), 0.0, 0, params, 4, &answer, &next));
  EXPECT_EQ(answer.location.x, 57.0);
}

// Places every metre of a 200 m corridor surveyed twice, walking +x (places 0-200, heading 0) and
// walking -x (201-401, heading pi). A scan's readings are gathered over the metres before it, so a
// place's fingerprint is that of `lag` metres behind it on its survey walk: a scan walking +x at t
// matches the +x places at t and the -x places at t - 2 lag, and the evidence's mean trails it.
struct SurveyedTwice {
  std::vector<Location> places;
  std::vector<float> headings;
};

SurveyedTwice CorridorWalkedBothWays() {
  SurveyedTwice s;
  for (int way = 0; way < 2; ++way) {
    for (int x = 0; x <= 200; ++x) {
      s.places.push_back(Location{0, 0, static_cast<double>(x), 0.0});
      s.headings.push_back(way == 0 ? 0.0f : static_cast<float>(M_PI));
    }
  }
  return s;
}

// The mean tracked error of a walk at `speed` m/s along +x, a scan every 2 s, through places
// surveyed both ways with a 2 m lag. The scan's own answer is its evidence's mean.
double LaggedWalkError(double heading_weight, double speed, const std::vector<float>* headings,
                       double* single_error) {
  const SurveyedTwice site = CorridorWalkedBothWays();
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 1.5);
  TrackParams params = WalkParams();
  params.mix = 1.0;  // the places' weights are the scan's: only the heading moves its answer
  params.smooth = true;
  params.accel_sigma = 0.3;
  params.measurement_sigma_m = 2.0;
  params.gate = 6.0;
  params.heading_weight = heading_weight;
  constexpr double kLag = 2.0;
  TrackState state;
  double tracked = 0.0, single = 0.0;
  int steps = 0;
  for (double t = 0.0; t < 100.0; t += 2.0, ++steps) {
    const double truth = 50.0 + speed * t;
    const double seen = truth + noise(rng);
    std::vector<PlaceEvidence> evidence;
    for (uint32_t p = 0; p < site.places.size(); ++p) {
      const double matched = p <= 200 ? seen : seen - 2.0 * kLag;
      const double d = site.places[p].x - matched;
      evidence.push_back(PlaceEvidence{p, -d * d / (2.0 * 2.0 * 2.0)});
    }
    std::sort(evidence.begin(), evidence.end(), [](const PlaceEvidence& a, const PlaceEvidence& b) {
      return a.log_weight > b.log_weight || (a.log_weight == b.log_weight && a.place < b.place);
    });
    evidence.resize(64);
    LocalizeResult answer;
    double wx = 0.0, wsum = 0.0;
    for (const PlaceEvidence& e : evidence) {
      const double w = std::exp(params.evidence_scale * (e.log_weight - evidence.front().log_weight));
      wx += w * site.places[e.place].x;
      wsum += w;
    }
    answer.location = Location{0, 0, wx / wsum, 0.0};
    answer.confidence = 1.0;
    single += std::abs(answer.location.x - truth);
    TrackState next;
    AdvanceTrack(site.places, evidence, state, steps == 0 ? 0.0 : 2.0, static_cast<int64_t>(t * 1000), params, 4,
                 &answer, &next, nullptr, headings);
    tracked += std::abs(answer.location.x - truth);
    state = next;
  }
  if (single_error != nullptr) *single_error = single / steps;
  return tracked / steps;
}

TEST(TrackFilterTest, TheTracksHeadingUndoesTheLagOfPlacesSurveyedTheOtherWay) {
  const std::vector<float> headings = CorridorWalkedBothWays().headings;
  double single = 0.0;
  const double blind = LaggedWalkError(0.0, 1.0, &headings, &single);
  const double headed = LaggedWalkError(2.0, 1.0, &headings, nullptr);
  EXPECT_LT(headed, 0.8 * blind) << "single " << single << " m";
}

// The anchor points the corridor's axis: it acts at a slow walk too (WiFine's walkers cover 1.5 m
// in 5 s), where a smoother's velocity is too small to trust.
TEST(TrackFilterTest, TheTracksHeadingActsAtASlowWalk) {
  const std::vector<float> headings = CorridorWalkedBothWays().headings;
  const double blind = LaggedWalkError(0.0, 0.3, &headings, nullptr);
  const double headed = LaggedWalkError(2.0, 0.3, &headings, nullptr);
  EXPECT_LT(headed, 0.85 * blind);
}

// The anchor is a running mean of the scans' own answers on one floor, carried only where the
// filter weighs headings, and starts again at the answer on another floor or a restart.
TEST(TrackFilterTest, TheAnchorFollowsTheScansAnswersOnOneFloor) {
  const SurveyedTwice site = CorridorWalkedBothWays();
  std::vector<PlaceEvidence> evidence;
  for (uint32_t p = 0; p < 64; ++p) evidence.push_back(PlaceEvidence{p, -0.01 * p});
  TrackParams params = WalkParams();
  // The state after a scan whose own answer is at `x` on `floor`, 2 s after `previous`.
  auto step = [&](const TrackState& previous, int32_t floor, double x) {
    LocalizeResult answer;
    answer.location = Location{0, floor, x, 0.0};
    answer.confidence = 1.0;
    TrackState next;
    AdvanceTrack(site.places, evidence, previous, previous.empty() ? 0.0 : 2.0, previous.timestamp_ms + 2000, params,
                 4, &answer, &next, nullptr, &site.headings);
    return next;
  };
  params.heading_weight = 0.0;
  EXPECT_FALSE(step(TrackState(), 0, 10.0).has_anchor);

  params.heading_weight = 2.0;
  const TrackState first = step(TrackState(), 0, 10.0);
  ASSERT_TRUE(first.has_anchor);
  EXPECT_EQ(first.anchor.x, 10.0);
  const TrackState second = step(first, 0, 20.0);
  ASSERT_TRUE(second.has_anchor);
  EXPECT_GT(second.anchor.x, 10.0);
  EXPECT_LT(second.anchor.x, 15.0);  // it trails the answers
  const TrackState third = step(second, 1, 30.0);
  ASSERT_TRUE(third.has_anchor);
  EXPECT_EQ(third.anchor.floor, 1);
  EXPECT_EQ(third.anchor.x, 30.0);
}

TEST(TrackFilterTest, TheHeadingWeightDoesNotActWithoutAHeading) {
  const std::vector<float> headings = CorridorWalkedBothWays().headings;
  // Heading weight 0 ignores the places' headings.
  EXPECT_EQ(LaggedWalkError(0.0, 1.0, &headings, nullptr), LaggedWalkError(0.0, 1.0, nullptr, nullptr));
  // A model without place headings, or whose places were not walked, leaves the answers alone.
  EXPECT_EQ(LaggedWalkError(2.0, 1.0, nullptr, nullptr), LaggedWalkError(0.0, 1.0, nullptr, nullptr));
  const std::vector<float> unknown(headings.size(), std::nanf(""));
  EXPECT_EQ(LaggedWalkError(2.0, 1.0, &unknown, nullptr), LaggedWalkError(0.0, 1.0, &unknown, nullptr));
}

// A walk whose scans alternate between sure ones (off by 1 m, sd; radius 1.5 m) and doubtful ones
// (off by 10 m; radius 15 m). `with_radii` false: the scans carry no radius (accuracy_m 0).
WalkErrors MixedWalk(const TrackParams& params, bool with_radii) {
  ScanNoise noise;
  noise.seed = 5;
  noise.sure_sd_m = 1.0;
  noise.doubtful_sd_m = 10.0;
  noise.sure_radius_m = with_radii ? 1.5 : 0.0;
  noise.doubtful_radius_m = with_radii ? 15.0 : 0.0;
  return Walk(params, noise);
}

TrackParams SmootherAlone() {
  TrackParams p = WalkParams();
  p.mix = 1.0;
  p.smooth = true;
  p.accel_sigma = 0.3;
  p.measurement_sigma_m = 5.0;
  p.gate = 4.0;
  return p;
}

// Weighing each answer by its own radius, the smoother follows the sure scans and discounts the
// doubtful ones: lower error than one error for every scan.
TEST(TrackFilterTest, TheScansOwnRadiusWeighsItsAnswerInTheSmoother) {
  TrackParams by_radius = SmootherAlone();
  by_radius.noise_per_radius = 1.0;
  const WalkErrors fixed = MixedWalk(SmootherAlone(), true);
  const WalkErrors weighed = MixedWalk(by_radius, true);
  EXPECT_EQ(weighed.restarts, 0);
  EXPECT_LT(fixed.tracked_m, fixed.single_m);
  EXPECT_LT(weighed.tracked_m, 0.5 * fixed.tracked_m)
      << "single " << fixed.single_m << " m, one error " << fixed.tracked_m << " m, by radius " << weighed.tracked_m;
}

// Scans without a radius (a file before the radii) are weighed with measurement_sigma_m, exactly
// as with noise_per_radius 0.
TEST(TrackFilterTest, ScansWithoutARadiusKeepTheSmoothersOneError) {
  TrackParams by_radius = SmootherAlone();
  by_radius.noise_per_radius = 1.0;
  const WalkErrors fixed = MixedWalk(SmootherAlone(), false);
  const WalkErrors weighed = MixedWalk(by_radius, false);
  EXPECT_EQ(weighed.tracked_m, fixed.tracked_m);
  EXPECT_EQ(weighed.restarts, fixed.restarts);
}

TEST(TrackFilterTest, ValidateRefusesOutOfRangeParameters) {
  EXPECT_TRUE(TrackParams{}.Validate().ok());
  TrackParams p;
  p.mix = 0.0;
  EXPECT_FALSE(p.Validate().ok());
  p = TrackParams{};
  p.speed_mps = std::nan("");
  EXPECT_FALSE(p.Validate().ok());
  for (double share : {-0.1, 1.1, std::nan("")}) {
    p = TrackParams{};
    p.single_share = share;
    EXPECT_FALSE(p.Validate().ok()) << share;
  }
  for (double weight : {-1.0, std::nan(""), HUGE_VAL}) {
    p = TrackParams{};
    p.heading_weight = weight;
    EXPECT_FALSE(p.Validate().ok()) << weight;
    p = TrackParams{};
    p.noise_per_radius = weight;
    EXPECT_FALSE(p.Validate().ok()) << weight;
  }
  for (double share : {-0.1, 1.1, std::nan("")}) {
    p = TrackParams{};
    p.network_share = share;
    EXPECT_FALSE(p.Validate().ok()) << share;
  }
  for (double gate : {0.0, -1.0, 51.0, std::nan("")}) {
    p = TrackParams{};
    p.network_gate_m = gate;
    EXPECT_FALSE(p.Validate().ok()) << gate;
  }
}

}  // namespace
}  // namespace fabloc
