// Fitting the tracking filter on held-out training sequences; see track_fitting.h.
#include "core/track_fitting.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "core/evaluation.h"
#include "core/site_model_impl.h"
#include "core/track_headings.h"
#include "core/track_sequences.h"
#include "core/training_split.h"
#include "core/track_token.h"

namespace fabloc {
namespace {

constexpr double kHeldOutShare = 0.25;
constexpr size_t kMinSteps = 30;          // fewer held-out steps than this fit nothing
constexpr size_t kMaxReplayedScans = 6000;  // per fold: bounds the fit's time on large sites
constexpr size_t kEvidencePlaces = 64;
constexpr double kRequiredGain = 0.01;    // of the single-scan mean error, on every fold
// Folds, each holding out other users (or phones) drawn with its own seed. One fold's users can
// be unlike the site's next users (UJIIndoorLoc's each surveyed their own part of the building):
// a filter fitted to one fold gained 13 % there and lost 3 % on the test users of a split.
constexpr size_t kFolds = 3;
constexpr uint64_t kFoldSeedStep = 0x9e3779b97f4a7c15ULL;

// The tracked answers' accuracy radii take as many spread bins as the single-scan ones (tuning.cc).
constexpr int kTrackedAccuracyBins = 4;
// Timestamps from this on (2001-09-09, in seconds) are read as Unix times: scans of different
// walkers with such clocks were taken at those moments, so their interleaving is real. Earlier
// ones are clocks that start with each walk (WiFine's at 0), which say nothing of that.
constexpr int64_t kUnixClockFrom = 1'000'000'000;

// One held-out scan, localized once: its truth, timestamp, single-scan answer and evidence.
struct Replay {
  Location truth;
  bool floor_mapped = false;  // the fold's model has places on the truth's floor
  int64_t timestamp_s = 0;
  LocalizeResult single;
  std::vector<PlaceEvidence> evidence;
};

struct Score {
  double mean_error_m = 0.0;
  double score = 0.0;
};

// One fold: its model's places (and their headings), its held-out tracks replayed, and how its
// scans answered alone score.
//
// Where the held-out scans' clocks are Unix times, two more ways to replay them, as a log keyed by
// something several walkers share (a phone id lent around, user ids lost) would mix them:
// UJIIndoorLoc's withheld test set, grouped by phone, has such tracks. A filter that follows one
// walker's answers into another's loses there, and the fit holds a setting to doing no worse than
// single scans on each (FitTrackParams). `interleaved`: every held-out scan as one sequence in time
// order, cut at gaps over kTrackGapSeconds (walkers who walked at the same time take turns in it;
// the training files' held-out users seldom did). `paired`: the tracks two by two, the second's
// clock moved to start with the first's, so that two walkers always take turns. A clock that starts
// with each walk (WiFine's, from 0) says nothing of which walks overlapped: neither is made.
struct FoldReplays {
  std::vector<Location> locations;
  std::vector<float> place_headings;
  WalkedNetwork network;  // the walks of the fold's kept scans
  int position_places = 1;
  std::vector<std::vector<Replay>> tracks;
  // A scan of an interleaved sequence: the replay (into `tracks`) and the time it is taken at.
  struct Step {
    const Replay* replay;
    int64_t timestamp_s;
  };
  std::vector<std::vector<Step>> interleaved, paired;
  size_t scans = 0, steps = 0, interleaved_steps = 0, paired_steps = 0;
  bool radii = true;  // every held-out scan's single-scan answer has an accuracy radius
  Score single, interleaved_single, paired_single;
};

const Replay& Deref(const Replay& r) { return r; }
const Replay& Deref(const FoldReplays::Step& s) { return *s.replay; }
int64_t TimeOf(const Replay& r) { return r.timestamp_s; }
int64_t TimeOf(const FoldReplays::Step& s) { return s.timestamp_s; }

// A tracked answer that looks its radius up by spread: the spread, its 2D error and the radius the
// scan's own single-scan answer had.
struct TrackedRadiusSample {
  double spread_m = 0.0, error_m = 0.0, single_radius_m = 0.0;
};

// Replays `tracks` (`fold.tracks`, or `fold.interleaved`) with `params`. `samples` (optional)
// receives each tracked answer that looks its radius up by spread (AdvanceTrack's tracked_spread_m)
// and whose truth lies on a floor the fold's model has places on, as the single-scan radii are
// calibrated (tuning.cc): a floor only the held-out users surveyed is the new-place probability's.
template <typename Track>
Score ReplaySequences(const FoldReplays& fold, const std::vector<Track>& tracks, const TrackParams& params,
                      std::vector<TrackedRadiusSample>* samples = nullptr) {
  MetricsAccumulator metrics;
  for (const Track& track : tracks) {
    TrackState state;
    for (size_t k = 0; k < track.size(); ++k) {
      const Replay& r = Deref(track[k]);
      LocalizeResult answer = r.single;
      const int64_t now_s = TimeOf(track[k]);
      const double elapsed = k == 0 ? 0.0 : static_cast<double>(now_s - TimeOf(track[k - 1]));
      TrackState next;
      double spread = -1.0;
      AdvanceTrack(fold.locations, r.evidence, state, elapsed, now_s * 1000, params, fold.position_places,
                   &answer, &next, nullptr, &fold.place_headings, samples != nullptr ? &spread : nullptr,
                   &fold.network);
      state = std::move(next);
      metrics.Add(r.truth, answer.location);
      if (spread >= 0.0 && r.floor_mapped) {
        samples->push_back(TrackedRadiusSample{
            spread, std::hypot(answer.location.x - r.truth.x, answer.location.y - r.truth.y), r.single.accuracy_m});
      }
    }
  }
  const EvalMetrics m = metrics.Finish();
  return Score{m.mean_error_m, m.score};
}

Score ReplayTracks(const FoldReplays& fold, const TrackParams& params,
                   std::vector<TrackedRadiusSample>* samples = nullptr) {
  return ReplaySequences(fold, fold.tracks, params, samples);
}

// Appends to `out` the steps of `all` (in time order) as sequences cut at kTrackGapSeconds.
void CutAtGaps(std::vector<FoldReplays::Step> all, std::vector<std::vector<FoldReplays::Step>>* out) {
  std::stable_sort(all.begin(), all.end(), [](const FoldReplays::Step& a, const FoldReplays::Step& b) {
    return a.timestamp_s < b.timestamp_s;
  });
  for (size_t k = 0; k < all.size(); ++k) {
    if (k == 0 || all[k].timestamp_s - all[k - 1].timestamp_s > kTrackGapSeconds) out->emplace_back();
    out->back().push_back(all[k]);
  }
}

// Fills `fold.interleaved` and `fold.paired` from `fold.tracks` (see FoldReplays), and their
// single-scan scores.
void Interleave(FoldReplays* fold) {
  if (fold->tracks.empty() || fold->tracks.front().front().timestamp_s < kUnixClockFrom) return;
  std::vector<FoldReplays::Step> all;
  for (const std::vector<Replay>& track : fold->tracks) {
    for (const Replay& r : track) all.push_back({&r, r.timestamp_s});
  }
  CutAtGaps(std::move(all), &fold->interleaved);
  for (size_t t = 0; t + 1 < fold->tracks.size(); t += 2) {
    const std::vector<Replay>& a = fold->tracks[t];
    const std::vector<Replay>& b = fold->tracks[t + 1];
    const int64_t shift = a.front().timestamp_s - b.front().timestamp_s;
    std::vector<FoldReplays::Step> both;
    for (const Replay& r : a) both.push_back({&r, r.timestamp_s});
    for (const Replay& r : b) both.push_back({&r, r.timestamp_s + shift});
    CutAtGaps(std::move(both), &fold->paired);
  }
  for (const auto& track : fold->interleaved) fold->interleaved_steps += track.size() - 1;
  for (const auto& track : fold->paired) fold->paired_steps += track.size() - 1;
  TrackParams off;
  off.enabled = false;
  fold->interleaved_single = ReplaySequences(*fold, fold->interleaved, off);
  if (!fold->paired.empty()) fold->paired_single = ReplaySequences(*fold, fold->paired, off);
}

// A setting replayed on every fold: the worst fold's tracked mean error as a share of its single-scan
// one (what the fit minimises: a setting must not lose on any fold's users), whether every fold's
// score is no lower than its single scans', and the scans' pooled figures.
struct FoldedScore {
  double worst_ratio = 1.0;
  bool scores_held = true;
  Score pooled;
  // The same on the folds' interleaved and paired sequences (FoldReplays), the worse of the two.
  double interleaved_worst_ratio = 0.0;
  bool interleaved_scores_held = true;
};

FoldedScore ReplayFolds(const std::vector<FoldReplays>& folds, const TrackParams& params) {
  FoldedScore out;
  out.worst_ratio = 0.0;
  double error_sum = 0.0, score_sum = 0.0;
  size_t scans = 0;
  for (const FoldReplays& fold : folds) {
    const Score s = ReplayTracks(fold, params);
    out.worst_ratio = std::max(out.worst_ratio, s.mean_error_m / fold.single.mean_error_m);
    if (s.score + 1e-12 < fold.single.score) out.scores_held = false;
    const double n = static_cast<double>(fold.scans);
    error_sum += n * s.mean_error_m;
    score_sum += n * s.score;
    scans += fold.scans;
    // Each held to single scans alone: one's gain must not hide the other's loss.
    for (const auto& [sequences, single] : {std::pair{&fold.interleaved, &fold.interleaved_single},
                                            std::pair{&fold.paired, &fold.paired_single}}) {
      if (sequences->empty()) continue;
      const Score mixed = ReplaySequences(fold, *sequences, params);
      out.interleaved_worst_ratio = std::max(out.interleaved_worst_ratio, mixed.mean_error_m / single->mean_error_m);
      if (mixed.score + 1e-12 < single->score) out.interleaved_scores_held = false;
    }
  }
  out.pooled = Score{error_sum / static_cast<double>(scans), score_sum / static_cast<double>(scans)};
  return out;
}

std::vector<TrackParams> PlaceGrid() {
  std::vector<TrackParams> grid;
  for (double speed : {0.5, 1.0, 2.0, 4.0})
    for (double scale : {0.15, 0.3, 0.6, 1.0})
      for (double mix : {0.02, 0.1, 0.3})
        for (double reset : {0.002, 0.02})
          for (double floor_penalty : {1.5, 4.0}) {
            TrackParams p;
            p.speed_mps = speed;
            p.evidence_scale = scale;
            p.mix = mix;
            p.reset_support = reset;
            p.floor_penalty = floor_penalty;
            grid.push_back(p);
          }
  return grid;
}

// The fold holding out the users `seed` draws: a model built from the other scans and the held-out
// tracks replayed once through it. No tracks (and no error) when the fold teaches nothing: too few
// held-out steps, or a model the kept scans cannot build (its users hear nothing the others do).
StatusOr<FoldReplays> MakeFold(const std::vector<LabelledScan>& scans, const TrainOptions& options,
                               const DetectorParams& detector, const AnswerOptions& answer, uint64_t seed) {
  FoldReplays fold;
  const HeldOutSplit split = SplitByUserOrPhone(scans, kHeldOutShare, seed);
  if (split.held_out.empty() || split.train.size() < 2) return fold;
  std::vector<LabelledScan> held_out;
  for (size_t i : split.held_out) held_out.push_back(scans[i]);
  std::vector<std::vector<size_t>> tracks = SplitIntoTracks(held_out);
  // Whole tracks, longest first, until the replay budget is spent: single scans teach nothing.
  std::stable_sort(tracks.begin(), tracks.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
  size_t used = 0;
  for (; used < tracks.size() && tracks[used].size() > 1 && fold.scans < kMaxReplayedScans; ++used) {
    fold.scans += tracks[used].size();
    fold.steps += tracks[used].size() - 1;
  }
  tracks.resize(used);
  if (fold.steps < kMinSteps) return FoldReplays();

  std::vector<LabelledScan> train;
  train.reserve(split.train.size());
  for (size_t i : split.train) train.push_back(scans[i]);
  TrainOptions fold_options = options;
  fold_options.progress = nullptr;
  auto model = BuildModelImpl(train, fold_options, detector);
  if (!model.ok()) return FoldReplays();
  std::vector<LabelledScan>().swap(train);
  SiteModel::Impl& impl = **model;
  impl.answer = answer;

  std::vector<double> ll;
  FingerprintMatches matches;
  for (const std::vector<size_t>& track : tracks) {
    std::vector<Replay>& out = fold.tracks.emplace_back();
    for (size_t i : track) {
      auto query = impl.encoder.Encode(held_out[i].readings);
      if (!query.ok()) return query.status().WithContext("tracking fit: held-out scan");
      const FingerprintMatches* used_matches = impl.FastEvidence(*query, AnswerMode::kPosterior, answer, &ll, &matches);
      Replay r;
      r.truth = held_out[i].location;
      r.floor_mapped = impl.places.HasFloor(r.truth.building, r.truth.floor);
      r.timestamp_s = held_out[i].timestamp;
      r.single = MakeFastAnswer(impl.places, ll, used_matches, AnswerMode::kPosterior, answer, 0);
      impl.ApplyRawKnn(held_out[i].readings, AnswerMode::kPosterior, answer, &r.single);
      CollectPlaceEvidence(impl.places, ll, used_matches, answer, kEvidencePlaces, &r.evidence);
      fold.radii = fold.radii && r.single.accuracy_m > 0.0;
      out.push_back(std::move(r));
    }
  }
  fold.locations = impl.places.locations();
  fold.place_headings = impl.place_headings;
  fold.network = std::move(impl.walked_network);
  fold.position_places = answer.position_places;
  TrackParams off;
  off.enabled = false;
  fold.single = ReplayTracks(fold, off);
  return fold;
}

// The tracked radii of `samples` (all folds but `left_out`, none = every fold): metres by spread,
// or (`relative`) factors of the scan's own radius by spread.
AccuracyCalibration FitTrackedRadii(const std::vector<std::vector<TrackedRadiusSample>>& samples, bool relative,
                                    size_t left_out) {
  std::vector<std::pair<double, double>> key_error;
  for (size_t f = 0; f < samples.size(); ++f) {
    if (f == left_out) continue;
    for (const TrackedRadiusSample& t : samples[f]) {
      key_error.emplace_back(t.spread_m, relative ? t.error_m / t.single_radius_m : t.error_m);
    }
  }
  // A factor may shrink the scan's radius; metres keep the single-scan radii's floor.
  return AccuracyCalibration::Fit(std::move(key_error), kTrackedAccuracyBins, false,
                                  relative ? 0.0 : AccuracyCalibration::kMinRadiusM);
}

// How far from kCoverage the radii fitted without each fold cover that fold, at worst.
double WorstLeftOutMiss(const std::vector<std::vector<TrackedRadiusSample>>& samples, bool relative) {
  double worst = 0.0;
  for (size_t f = 0; f < samples.size(); ++f) {
    const AccuracyCalibration c = FitTrackedRadii(samples, relative, f);
    if (!c.calibrated() || samples[f].empty()) return 1.0;
    size_t covered = 0;
    for (const TrackedRadiusSample& t : samples[f]) {
      covered += t.error_m <= c.Radius(t.spread_m) * (relative ? t.single_radius_m : 1.0);
    }
    const double coverage = static_cast<double>(covered) / static_cast<double>(samples[f].size());
    worst = std::max(worst, std::abs(coverage - AccuracyCalibration::kCoverage));
  }
  return worst;
}

// Calibrates `params`' tracked radii on the folds' tracked answers. Which kind (metres, or factors
// of the scan's own radius, which follows how well the survey explains each scan and so a user
// who errs more than others) is chosen by the folds: the one whose radii, fitted without a fold,
// cover that fold closest to kCoverage at worst. Factors need every scan's own radius.
void CalibrateTrackedRadii(const std::vector<std::vector<TrackedRadiusSample>>& samples, TrackParams* params,
                           TrackFit* fit) {
  params->accuracy = AccuracyCalibration();
  params->accuracy_relative = false;
  size_t answers = 0;
  bool single_radii = true;
  for (const auto& fold : samples) {
    answers += fold.size();
    for (const TrackedRadiusSample& t : fold) single_radii = single_radii && t.single_radius_m > 0.0;
  }
  fit->tracked_radius_answers = answers;
  if (answers == 0) return;
  bool relative = false;
  if (single_radii && samples.size() > 1) {
    fit->tracked_radius_miss_m = WorstLeftOutMiss(samples, false);
    fit->tracked_radius_miss_relative = WorstLeftOutMiss(samples, true);
    relative = fit->tracked_radius_miss_relative < fit->tracked_radius_miss_m;
  }
  params->accuracy = FitTrackedRadii(samples, relative, samples.size());
  params->accuracy_relative = relative;
}

}  // namespace

StatusOr<TrackFit> FitTrackParams(const std::vector<LabelledScan>& scans, const TrainOptions& options,
                                  const DetectorParams& detector, const AnswerOptions& answer) {
  TrackFit fit;
  std::vector<FoldReplays> folds;
  for (size_t k = 0; k < kFolds; ++k) {
    auto fold = MakeFold(scans, options, detector, answer, (options.split.seed ^ 0x7ac4ULL) + k * kFoldSeedStep);
    if (!fold.ok()) return fold.status();
    if (fold->tracks.empty() || !(fold->single.mean_error_m > 0.0)) continue;
    // Another seed may draw the same users: a fold counts once.
    const bool repeated = std::any_of(folds.begin(), folds.end(), [&](const FoldReplays& f) {
      return f.scans == fold->scans && f.single.mean_error_m == fold->single.mean_error_m;
    });
    if (!repeated) folds.push_back(std::move(fold).value());
  }
  // After the folds stop moving: the interleaved sequences point into their tracks.
  for (FoldReplays& fold : folds) Interleave(&fold);
  if (folds.empty()) return fit;

  TrackParams off;
  off.enabled = false;
  const FoldedScore single = ReplayFolds(folds, off);
  fit.fitted = true;
  fit.folds = folds.size();
  for (const FoldReplays& fold : folds) fit.held_out_steps += fold.steps;
  fit.single_mean_error_m = single.pooled.mean_error_m;
  fit.single_score = single.pooled.score;
  // The place filter first (mix = 1 leaves it out), then the smoother on top of the best of it.
  TrackParams chosen;
  chosen.mix = 1.0;
  FoldedScore best = ReplayFolds(folds, chosen);
  auto consider = [&](const TrackParams& candidate) {
    const FoldedScore s = ReplayFolds(folds, candidate);
    if (!s.scores_held || !s.interleaved_scores_held || s.interleaved_worst_ratio > 1.0) return;
    if (s.worst_ratio < best.worst_ratio) best = s, chosen = candidate;
  };
  for (const TrackParams& candidate : PlaceGrid()) consider(candidate);
  // The answers' own error: one for every scan, or (noise_per_radius) a number of each scan's own
  // accuracy radius, where the site's answers have radii.
  const bool radii = std::all_of(folds.begin(), folds.end(), [](const FoldReplays& f) { return f.radii; });
  const bool headings =
      std::all_of(folds.begin(), folds.end(), [](const FoldReplays& f) { return !f.place_headings.empty(); });
  // The smoother, the headings' weight and the single-scan share each depend on the others: two
  // rounds, the second fitting each again with the others as the first chose them.
  for (int round = 0; round < 2; ++round) {
    const TrackParams unsmoothed = chosen;
    for (double accel : {0.1, 0.3, 1.0})
      for (double gate : {2.5, 4.0}) {
        TrackParams candidate = unsmoothed;
        candidate.smooth = true;
        candidate.accel_sigma = accel;
        candidate.gate = gate;
        candidate.noise_per_radius = 0.0;
        for (double sigma : {3.0, 6.0, 10.0}) {
          candidate.measurement_sigma_m = sigma;
          consider(candidate);
        }
        if (!radii) continue;
        candidate.measurement_sigma_m = TrackParams().measurement_sigma_m;
        for (double per_radius : {1.0, 2.0, 3.0, 4.0, 6.0, 8.0}) {
          candidate.noise_per_radius = per_radius;
          consider(candidate);
        }
      }
    // Then the weight of the places' headings, where the site's places have them.
    if (headings) {
      const TrackParams unheaded = chosen;
      for (double weight : {0.0, 0.5, 1.0, 2.0, 4.0, 8.0}) {
        TrackParams candidate = unheaded;
        candidate.heading_weight = weight;
        consider(candidate);
      }
    }
    // Last, the answer's share of the scan's own single-scan position: it changes no carried state.
    // At 1 the position is the scan's own wherever the track keeps its floor, and the filter decides
    // only the floors of unsure scans.
    const TrackParams filtered = chosen;
    for (double share : {0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0}) {
      TrackParams candidate = filtered;
      candidate.single_share = share;
      consider(candidate);
    }
  }
  // Last, matching the answers onto the walked network, where every fold's kept scans were walked.
  const bool walked = std::all_of(folds.begin(), folds.end(), [](const FoldReplays& f) { return !f.network.empty(); });
  if (walked) {
    const TrackParams unmatched = chosen;
    for (double share : {0.25, 0.5, 0.75, 1.0})
      for (double gate : {2.0, 4.0, 8.0}) {
        TrackParams candidate = unmatched;
        candidate.network_share = share;
        candidate.network_gate_m = gate;
        consider(candidate);
      }
  }
  if (!(best.worst_ratio <= 1.0 - kRequiredGain) || !best.scores_held) chosen = off, best = single;
  // The chosen filter's own radii, on its tracked answers over every fold: the radius a tracked
  // answer of a spread needs is not a single scan's of that spread (the filter and the smoother move
  // the answer away from the places it averaged). The answers' positions do not depend on them.
  std::vector<std::vector<TrackedRadiusSample>> samples(folds.size());
  for (size_t f = 0; f < folds.size(); ++f) ReplayTracks(folds[f], chosen, &samples[f]);
  CalibrateTrackedRadii(samples, &chosen, &fit);
  fit.params = chosen;
  fit.worst_fold_ratio = best.worst_ratio;
  for (const FoldReplays& fold : folds) fit.interleaved_steps += fold.interleaved_steps + fold.paired_steps;
  fit.interleaved_worst_ratio = fit.interleaved_steps > 0 ? ReplayFolds(folds, chosen).interleaved_worst_ratio : 1.0;
  fit.tracked_mean_error_m = best.pooled.mean_error_m;
  fit.tracked_score = best.pooled.score;
  return fit;
}

namespace {

// The headings of `impl`'s places, found again from the scans it was trained on (a file older than
// version 6 stores none): the training split of its seed picks the same scans as places, which
// their locations confirm. Empty when they do not match.
std::vector<float> PlaceHeadingsFromTraining(const SiteModel::Impl& impl, const std::vector<LabelledScan>& scans,
                                             const SplitOptions& split_options) {
  const TrainingSplit split = SplitForTraining(scans, split_options);
  const std::vector<Location>& locations = impl.places.locations();
  if (split.places.size() != locations.size()) return {};
  const std::vector<float> headings = ScanHeadings(scans);
  std::vector<float> out;
  out.reserve(split.places.size());
  for (size_t k = 0; k < split.places.size(); ++k) {
    const Location& a = scans[split.places[k]].location;
    if (a.building != locations[k].building || a.floor != locations[k].floor || a.x != locations[k].x ||
        a.y != locations[k].y) {
      return {};
    }
    out.push_back(headings[split.places[k]]);
  }
  return out;
}

}  // namespace

StatusOr<std::shared_ptr<const SiteModel>> RefitTrackFilter(const SiteModel& model,
                                                            const std::vector<LabelledScan>& scans, TrackFit* fit) {
  const SiteModel::Impl& impl = model.impl();
  TrainOptions options;
  options.bins = model.info().bins;
  options.split.seed = model.info().seed;
  options.new_place_prior = impl.answer.new_place_prior;
  auto refit = FitTrackParams(scans, options, impl.detector, impl.answer);
  if (!refit.ok()) return refit.status().WithContext("refitting the tracking filter");
  auto changed = std::make_shared<SiteModel::Impl>(impl);
  if (changed->place_headings.empty()) changed->place_headings = PlaceHeadingsFromTraining(impl, scans, options.split);
  // A file before format 11 stores no network: the training walks give it again.
  if (changed->walked_network.empty()) changed->walked_network = WalkedNetwork::FromWalks(scans);
  changed->track = refit->params;
  changed->track_key = TrackKeyOf(SiteModel(changed).Serialize());
  if (fit != nullptr) *fit = *refit;
  return std::shared_ptr<const SiteModel>(std::make_shared<SiteModel>(std::move(changed)));
}

}  // namespace fabloc
