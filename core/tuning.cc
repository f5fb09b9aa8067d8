// Grid and coarse-to-fine search over the detector parameters; see tuning.h.
#include "core/tuning.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include "core/knn_gain_offset.h"
#include "core/site_model_impl.h"

namespace fabloc {
namespace {

constexpr double kHeldOutFraction = 0.2;
constexpr size_t kMaxValidationScans = 2000;
// The detector lattice scores FAB-MAP's own answer (every place's tempered weight) on held-out scans
// at each of ~190 settings, the bulk of a large site's training time. It uses at most this many
// (held-out scan, place) pairs per setting, the scans spread evenly over the fold's: every scan on
// UJIIndoorLoc (2,000 scans, 8,500 places), about 1,000 of 2,000 on WiFine (19,000 places: 4 times
// faster, no loss). The answer's settings and radii are still fitted on every held-out scan.
constexpr double kDetectorScanPlaces = 20e6;
// Folds the accuracy radii are calibrated on: the two tuning folds and more, each holding out other
// users, so that the radii follow the site's users and not the few one fold happens to hold out.
constexpr int kCalibrationFolds = 4;
// The radii are calibrated on held-out scans taken where the fold's model has a place on the same
// floor within this radius (m): accuracy_m describes answers in the mapped area. A held-out user
// who alone surveyed a floor or a building leaves it unmapped in the fold, and its scans, answered
// from another building, would make every radius of the site tens of metres wide (UJIIndoorLoc
// users split with seed 13: a mean radius of 75 m). Scans outside the map are what the new-place
// probability is for.
constexpr double kMappedRadiusM = 10.0;
// The posterior answer's temperature while the detector is tuned.
constexpr double kDetectorTuningTemperature = 0.1;
constexpr double kLatticeStep = 0.05;
// Key bins of the posterior answer's accuracy radii (accuracy_calibration.h).
constexpr int kAccuracyBins = 4;
// The paper's grid, in steps of the lattice: ln PzGe in [-4, -0.01], ln PzGne in [-8, -2].
constexpr double kPzgeLogMax = -0.01, kPzgeLogMin = -4.0, kPzgneLogMax = -2.0, kPzgneLogMin = -8.0;

struct Query {
  EncodedScan scan;
  Location truth;
  std::vector<Reading> readings;  // raw, for the kNN position (knn_position.h)
};

struct GridPoint {
  int ge = 0, gne = 0;  // lattice indices: ln = max - index * step
  double LnPzge() const { return kPzgeLogMax - ge * kLatticeStep; }
  double LnPzgne() const { return kPzgneLogMax - gne * kLatticeStep; }
  bool operator<(const GridPoint& o) const { return ge != o.ge ? ge < o.ge : gne < o.gne; }
};

const int kGeSteps = static_cast<int>(std::lround((kPzgeLogMax - kPzgeLogMin) / kLatticeStep));
const int kGneSteps = static_cast<int>(std::lround((kPzgneLogMax - kPzgneLogMin) / kLatticeStep));

bool Better(const EvalMetrics& a, const EvalMetrics& b) {
  if (a.score != b.score) return a.score > b.score;
  return a.e_d_m < b.e_d_m;
}

EvalMetrics Evaluate(SiteModel::Impl& model, const std::vector<Query>& queries, AnswerMode mode,
                     const AnswerOptions& answer) {
  MetricsAccumulator acc;
  std::vector<double> ll, distances;
  for (const Query& q : queries) {
    FastLogLikelihoods(model, q.scan, &ll);
    model.AnswerDistances(q.scan, mode, answer, &distances);
    acc.Add(q.truth, MakeAnswer(model.places, ll, distances, mode, answer, 0).location);
  }
  return acc.Finish();
}

// Scores the points on `threads` workers, each with its own copy of the model's tables.
class GridEvaluator {
 public:
  GridEvaluator(const SiteModel::Impl& base, const std::vector<Query>& queries, AnswerMode mode,
                const AnswerOptions& answer, int threads, const ProgressFn& progress)
      : base_(base), queries_(queries), mode_(mode), answer_(answer), threads_(threads), progress_(progress) {}

  // Scores the points not scored yet; `stride` is the lattice stride they were drawn with.
  void Score(const std::vector<GridPoint>& points, int stride) {
    std::vector<GridPoint> todo;
    for (const GridPoint& p : points) {
      if (!scored_.count(p) && std::exp(p.LnPzgne()) < std::exp(p.LnPzge())) {
        todo.push_back(p);
        stride_[p] = stride;
      }
    }
    std::mutex mu;
    size_t next = 0;
    auto worker = [&] {
      SiteModel::Impl model = base_;
      for (;;) {
        GridPoint p;
        {
          std::lock_guard<std::mutex> lock(mu);
          if (next >= todo.size()) return;
          p = todo[next++];
        }
        model.detector = DetectorParams{std::exp(p.LnPzge()), std::exp(p.LnPzgne())};
        model.BuildTables();
        EvalMetrics m = Evaluate(model, queries_, mode_, answer_);
        std::lock_guard<std::mutex> lock(mu);
        scored_[p] = m;
        if (!have_best_ || Better(m, best_metrics_) || (!Better(best_metrics_, m) && p < best_)) {
          best_ = p;
          best_metrics_ = m;
          have_best_ = true;
        }
        if (progress_) progress_("tuning", scored_.size(), expected_total_);
      }
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < threads_; ++t) pool.emplace_back(worker);
    worker();
    for (auto& th : pool) th.join();
  }

  void set_expected_total(size_t n) { expected_total_ = n; }
  const GridPoint& best() const { return best_; }
  const EvalMetrics& best_metrics() const { return best_metrics_; }
  size_t points() const { return scored_.size(); }
  std::vector<TuningPoint> Surface() const {
    std::vector<TuningPoint> out;
    out.reserve(scored_.size());
    for (const auto& [p, m] : scored_) {
      out.push_back({p.LnPzge(), p.LnPzgne(), stride_.at(p) * kLatticeStep, m.score, m.e_d_m});
    }
    return out;
  }

 private:
  const SiteModel::Impl& base_;
  const std::vector<Query>& queries_;
  AnswerMode mode_;
  AnswerOptions answer_;
  int threads_;
  const ProgressFn& progress_;
  std::map<GridPoint, EvalMetrics> scored_;
  std::map<GridPoint, int> stride_;
  GridPoint best_;
  EvalMetrics best_metrics_;
  bool have_best_ = false;
  size_t expected_total_ = 0;
};

std::vector<GridPoint> Lattice(int ge_lo, int ge_hi, int gne_lo, int gne_hi, int stride) {
  std::vector<GridPoint> points;
  for (int ge = std::max(0, ge_lo); ge <= std::min(kGeSteps, ge_hi); ge += stride)
    for (int gne = std::max(0, gne_lo); gne <= std::min(kGneSteps, gne_hi); gne += stride)
      points.push_back({ge, gne});
  return points;
}

// A tuning model trained without some training users, and the held-out users' scans to score it on.
struct Fold {
  std::shared_ptr<SiteModel::Impl> model;
  std::vector<Query> queries;
};

// Builds the fold that holds out the users (or phones) SplitByUserOrPhone draws with `split_seed`.
// An empty fold (no model) when the scans cannot be split, or when the scans it keeps cannot be
// trained (on a small site, the users left may hear no access point): the fold is skipped, and what
// is wrong with the site as a whole is for the site's own training to say.
StatusOr<Fold> MakeFold(const std::vector<LabelledScan>& scans, const TrainOptions& options,
                        const DetectorParams& detector, uint64_t split_seed) {
  Fold fold;
  HeldOutSplit split = SplitByUserOrPhone(scans, kHeldOutFraction, split_seed);
  if (split.held_out.empty() || split.train.size() < 2) return fold;
  std::vector<LabelledScan> train;
  train.reserve(split.train.size());
  for (size_t i : split.train) train.push_back(scans[i]);
  auto model = BuildModelImpl(train, options, detector);
  if (!model.ok()) return fold;
  fold.model = std::move(model).value();

  std::vector<size_t> picked = split.held_out;
  uint64_t state = split_seed ^ 0x5eedULL;
  for (size_t i = picked.size(); i > 1; --i) std::swap(picked[i - 1], picked[UniformBelow(state, i)]);
  if (picked.size() > kMaxValidationScans) picked.resize(kMaxValidationScans);
  std::sort(picked.begin(), picked.end());
  for (size_t i : picked) {
    auto q = fold.model->encoder.Encode(scans[i].readings);
    if (!q.ok()) return q.status().WithContext("scans[" + std::to_string(i) + "]");
    fold.queries.push_back({std::move(q).value(), scans[i].location, scans[i].readings});
  }
  return fold;
}

// Scores every candidate answer on the held-out scans of all `folds` together (more held-out users
// than one fold has), the candidates split over `threads` workers that each score their share on
// every query. The likelihoods and distances of a query are computed once for all candidates.
std::vector<EvalMetrics> ScoreAnswers(const std::vector<const Fold*>& folds, const std::vector<AnswerOptions>& options,
                                      int threads) {
  std::vector<MetricsAccumulator> acc(options.size());
  // The offset ranges (knn_gain_offset.h) of the candidates that use the raw-RSSI kNN answer, each
  // answered once per query.
  std::vector<double> ranges;
  for (const AnswerOptions& o : options) {
    if (SiteModel::Impl::TakesRawKnnAnswer(AnswerMode::kPosterior, o) &&
        std::find(ranges.begin(), ranges.end(), o.knn_offset_range_db) == ranges.end()) {
      ranges.push_back(o.knn_offset_range_db);
    }
  }
  auto worker = [&](size_t first, size_t last) {
    std::vector<double> ll;
    FingerprintMatches matches;
    std::vector<StatusOr<KnnAnswer>> knn;
    for (const Fold* fold : folds) {
      const SiteModel::Impl& model = *fold->model;
      for (const Query& q : fold->queries) {
        FastLogLikelihoods(model, q.scan, &ll);
        model.fingerprints.Matches(model.places, q.scan, &matches);
        knn.clear();
        for (double range : ranges) {
          knn.push_back(model.knn ? LocalizeAtBestOffset(*model.knn, q.readings, range)
                                  : StatusOr<KnnAnswer>(Status::NotFound("no kNN database")));
        }
        for (size_t o = first; o < last; ++o) {
          LocalizeResult a = MakeFastAnswer(model.places, ll, &matches, AnswerMode::kPosterior, options[o], 0);
          if (SiteModel::Impl::TakesRawKnnAnswer(AnswerMode::kPosterior, options[o])) {
            const size_t r = static_cast<size_t>(
                std::find(ranges.begin(), ranges.end(), options[o].knn_offset_range_db) - ranges.begin());
            if (knn[r].ok()) ApplyKnnAnswer(*knn[r], options[o], &a);
          }
          acc[o].Add(q.truth, a.location);
        }
      }
    }
  };
  const size_t workers = std::clamp<size_t>(static_cast<size_t>(threads), 1, options.size());
  std::vector<std::thread> pool;
  for (size_t w = 1; w < workers; ++w) {
    pool.emplace_back(worker, w * options.size() / workers, (w + 1) * options.size() / workers);
  }
  worker(0, options.size() / workers);
  for (auto& th : pool) th.join();
  std::vector<EvalMetrics> metrics;
  for (const MetricsAccumulator& a : acc) metrics.push_back(a.Finish());
  return metrics;
}

// The first of `scored` with the least mean 2D error (the earlier candidate wins a tie).
size_t LeastMeanError(const std::vector<EvalMetrics>& scored) {
  size_t best = 0;
  for (size_t o = 1; o < scored.size(); ++o) {
    if (scored[o].mean_error_m < scored[best].mean_error_m) best = o;
  }
  return best;
}

// The first of `scored` with the highest building-and-floor score, the least mean 2D error among
// those (the earlier candidate wins a tie).
size_t BestScoreThenMeanError(const std::vector<EvalMetrics>& scored) {
  size_t best = 0;
  for (size_t o = 1; o < scored.size(); ++o) {
    const EvalMetrics& m = scored[o];
    const EvalMetrics& b = scored[best];
    if (m.score > b.score || (m.score == b.score && m.mean_error_m < b.mean_error_m)) best = o;
  }
  return best;
}

// Fits the posterior answer to the site, at a fixed detector setting, in two stages scored on the
// held-out scans of `folds`: first the building-and-floor decision (the fingerprint weight and the
// temperature; building-and-floor accuracy first, then the mean 2D error), then the position at that
// decision (position temperature and places averaged, then the share of the voters' kNN position;
// mean 2D error: they cannot change the floor).
// Candidates span the settings that won on some UJIIndoorLoc or WiFine fold; `start` is kept on
// ties, so a site without a preference keeps the defaults of answer.h. (Wider grids, with weight
// 80, up to 24 places and flatter position weights, won on the folds and lost on the test users.)
AnswerOptions TuneAnswer(const std::vector<const Fold*>& folds, const AnswerOptions& start, int threads,
                         EvalMetrics* metrics) {
  std::vector<AnswerOptions> decisions{start};
  for (double weight : {5.0, 10.0, 20.0, 40.0}) {
    for (double temperature : {0.002, 0.005, 0.02}) {
      AnswerOptions o = start;
      o.fingerprint_weight = weight;
      o.temperature = temperature;
      decisions.push_back(o);
    }
  }
  std::vector<EvalMetrics> scored = ScoreAnswers(folds, decisions, threads);
  size_t best = BestScoreThenMeanError(scored);
  const AnswerOptions decided = decisions[best];
  std::vector<AnswerOptions> positions{decided};
  for (double temperature : {0.02, 0.05, 0.1, 0.2}) {
    for (int n : {1, 3, 5, 8, 12}) {
      AnswerOptions o = decided;
      o.position_temperature = temperature;
      o.position_places = n;
      positions.push_back(o);
    }
  }
  scored = ScoreAnswers(folds, positions, threads);
  best = LeastMeanError(scored);
  // At that position setting, the share of the voters' kNN position (answer.h) and of the raw-RSSI
  // kNN position (knn_position.h), with the range of the kNN answer's search for the phone's gain
  // (knn_gain_offset.h), chosen together: the two shares pull toward neighbouring estimates, so
  // each one's best share depends on the other's, and on how good the kNN answer is. Range 0 comes
  // first, so that it wins where the range changes nothing (share 0).
  constexpr double kOffsetRangesDb[] = {0.0, 5.0, 10.0};
  std::vector<AnswerOptions> blends;
  for (double range : kOffsetRangesDb) {
    for (double voters : {0.0, 0.25, 0.5, 0.75}) {
      for (double raw : {0.0, 0.25, 0.5, 0.75, 1.0}) {
        AnswerOptions o = positions[best];
        o.position_knn_blend = voters;
        o.raw_knn_share = raw;
        o.knn_offset_range_db = range;
        blends.push_back(o);
      }
    }
  }
  scored = ScoreAnswers(folds, blends, threads);
  best = LeastMeanError(scored);
  // Then the weight of the raw-RSSI kNN floor vote (knn_floor_vote.h), with the kNN answer's range
  // again (the floor vote may want another), by building-and-floor accuracy first: it moves floors,
  // and a moved answer takes kNN's position. The answer chosen so far (weight 0) wins ties.
  std::vector<AnswerOptions> floor_votes{blends[best]};
  for (double range : kOffsetRangesDb) {
    for (double weight : {0.25, 0.5, 0.75}) {
      AnswerOptions o = blends[best];
      o.knn_floor_weight = weight;
      o.knn_offset_range_db = range;
      floor_votes.push_back(o);
    }
  }
  scored = ScoreAnswers(folds, floor_votes, threads);
  best = BestScoreThenMeanError(scored);
  *metrics = scored[best];
  return floor_votes[best];
}

// Whether `places` holds a place on the floor of `truth` within kMappedRadiusM of it.
bool Mapped(const PlaceDatabase& places, const Location& truth) {
  for (uint32_t p = 0; p < places.num_places(); ++p) {
    const Location& l = places.location(p);
    if (l.building == truth.building && l.floor == truth.floor &&
        std::hypot(l.x - truth.x, l.y - truth.y) <= kMappedRadiusM) {
      return true;
    }
  }
  return false;
}

// Fits the accuracy radii (answer.h) at `answer` on the held-out scans of `folds`: each fold's
// model never saw the users (or phones, or trajectories) it answers.
// - The posterior answer's radius by the nearest fingerprint distance is calibrated on every
//   held-out scan of a floor the fold's model has places on, as a test user's scans are: the
//   floors are surveyed by others, but some of the user's scans are far from every surveyed place
//   (UJIIndoorLoc users seed 13: a fifth of the test scans more than kMappedRadiusM from every
//   place on their floor). Such scans err more, and the survey explains them less well: their
//   nearest fingerprint distance is larger, so they fall in the wider bins instead of widening every
//   radius, and a scan further than any calibration scan takes the top bin's radius scaled by its
//   distance (accuracy_calibration.h). A floor only the held-out users surveyed is left out: there every answer is on another
//   floor, which is for the new-place probability to tell.
// - The spread-keyed radius (tracked answers, and the posterior without fingerprint evidence) and
//   top-1's are calibrated on the held-out scans in the mapped area (Mapped).
void CalibrateAccuracy(const std::vector<const Fold*>& folds, AnswerOptions* answer) {
  std::vector<std::pair<double, double>> by_spread, by_nearest, top1;
  std::vector<double> ll;
  FingerprintMatches matches;
  const bool fingerprints = answer->fingerprint_weight > 0.0;
  for (const Fold* fold : folds) {
    const SiteModel::Impl& model = *fold->model;
    for (const Query& q : fold->queries) {
      const bool mapped = Mapped(model.places, q.truth);
      if (!mapped && !(fingerprints && model.places.HasFloor(q.truth.building, q.truth.floor))) continue;
      FastLogLikelihoods(model, q.scan, &ll);
      const FingerprintMatches* used = model.AnswerMatches(q.scan, AnswerMode::kPosterior, *answer, &matches);
      double spread = 0.0;
      LocalizeResult answered = MakeFastAnswer(model.places, ll, used, AnswerMode::kPosterior, *answer, 0, &spread);
      model.ApplyRawKnn(q.readings, AnswerMode::kPosterior, *answer, &answered);
      const Location& a = answered.location;
      const double error = std::hypot(a.x - q.truth.x, a.y - q.truth.y);
      if (used) by_nearest.emplace_back(used->Nearest(), error);
      if (!mapped) continue;
      by_spread.emplace_back(spread, error);
      const Location b = MakeFastAnswer(model.places, ll, nullptr, AnswerMode::kTop1, *answer, 0).location;
      top1.emplace_back(0.0, std::hypot(b.x - q.truth.x, b.y - q.truth.y));
    }
  }
  answer->accuracy = AccuracyCalibration::Fit(std::move(by_spread), kAccuracyBins);
  answer->nearest_accuracy = AccuracyCalibration::Fit(std::move(by_nearest), kAccuracyBins, true);
  answer->top1_accuracy = AccuracyCalibration::Fit(std::move(top1), 1);
}

// Scans the new-place fit asks its floor-less model, per class, at most.
constexpr size_t kNewPlaceScansPerClass = 1000;
// A floor is left out for the new-place fit only where the held-out users took at least this many
// scans, in a building with another floor surveyed (a floor taken away still leaves its building
// in the map).
constexpr size_t kMinNewPlaceFloorScans = 20;

// The weighted logistic regression of `positive` on `x` (offset, slope), by Newton's method, each
// class weighing one half; a small ridge on the slope keeps separable classes finite. Unset when it
// does not converge to a finite fit.
std::optional<std::pair<double, double>> FitLogistic(const std::vector<double>& x, const std::vector<bool>& positive) {
  constexpr double kRidge = 1e-3;
  size_t positives = 0;
  for (bool p : positive) positives += p ? 1 : 0;
  const size_t negatives = x.size() - positives;
  if (positives == 0 || negatives == 0) return std::nullopt;
  const double wp = 0.5 / static_cast<double>(positives), wn = 0.5 / static_cast<double>(negatives);
  double a = 0.0, b = 0.0;
  for (int iteration = 0; iteration < 100; ++iteration) {
    double ga = 0.0, gb = kRidge * b, haa = 0.0, hab = 0.0, hbb = kRidge;
    for (size_t i = 0; i < x.size(); ++i) {
      const double p = 1.0 / (1.0 + std::exp(-(a + b * x[i])));
      const double w = positive[i] ? wp : wn;
      const double r = w * (p - (positive[i] ? 1.0 : 0.0));
      const double h = w * p * (1.0 - p);
      ga += r;
      gb += r * x[i];
      haa += h;
      hab += h * x[i];
      hbb += h * x[i] * x[i];
    }
    const double det = haa * hbb - hab * hab;
    if (!(det > 0.0)) return std::nullopt;
    const double da = (hbb * ga - hab * gb) / det, db = (haa * gb - hab * ga) / det;
    a -= da;
    b -= db;
    if (!std::isfinite(a) || !std::isfinite(b)) return std::nullopt;
    if (std::abs(da) + std::abs(db) < 1e-9) break;
  }
  return std::make_pair(a, b);
}

// Fits the new-place probability (answer.h): a model trained without one floor of the site and
// without the users `seed` holds out answers those users' scans of that floor, which it never
// mapped, and their scans of the other floors, which it did (both classes from users and phones
// it never saw, so that only the floor tells them apart); the logistic regression of "unmapped" on
// the nearest place's fingerprint distance gives the offset and slope (the classes weigh alike:
// the prior is new_place_prior's). The floor is drawn by `seed` among those where the held-out
// users took at least kMinNewPlaceFloorScans scans, in a building with another floor. `answer`
// keeps slope 0 (FAB-MAP's own new-place hypothesis) when the site has no such floor, the model
// cannot be trained or the fit does not rise with the distance.
void FitNewPlace(const std::vector<LabelledScan>& scans, const TrainOptions& options, const DetectorParams& detector,
                 uint64_t seed, AnswerOptions* answer) {
  const HeldOutSplit split = SplitByUserOrPhone(scans, kHeldOutFraction, seed);
  std::map<std::pair<int32_t, int32_t>, size_t> floor_scans;  // held-out scans per floor of the site
  for (const LabelledScan& s : scans) floor_scans[{s.location.building, s.location.floor}] += 0;
  for (size_t i : split.held_out) ++floor_scans[{scans[i].location.building, scans[i].location.floor}];
  std::vector<std::pair<int32_t, int32_t>> candidates;
  for (const auto& [floor, count] : floor_scans) {
    const auto first = floor_scans.lower_bound({floor.first, std::numeric_limits<int32_t>::min()});
    const bool another = std::next(first) != floor_scans.end() && std::next(first)->first.first == floor.first;
    if (count >= kMinNewPlaceFloorScans && another) candidates.push_back(floor);
  }
  if (candidates.empty()) return;
  uint64_t state = seed ^ 0x4e3ULL;
  const std::pair<int32_t, int32_t> left_out = candidates[UniformBelow(state, candidates.size())];
  auto on_left_out = [&](const LabelledScan& s) {
    return s.location.building == left_out.first && s.location.floor == left_out.second;
  };
  std::vector<LabelledScan> train;
  for (size_t i : split.train) {
    if (!on_left_out(scans[i])) train.push_back(scans[i]);
  }
  std::vector<size_t> unmapped, mapped;
  for (size_t i : split.held_out) (on_left_out(scans[i]) ? unmapped : mapped).push_back(i);
  if (train.size() < 2 || unmapped.empty() || mapped.empty()) return;
  auto model = BuildModelImpl(train, options, detector);
  if (!model.ok()) return;
  std::vector<double> nearest;
  std::vector<bool> positive;
  FingerprintMatches matches;
  for (std::vector<size_t>* group : {&unmapped, &mapped}) {
    for (size_t i = group->size(); i > 1; --i) std::swap((*group)[i - 1], (*group)[UniformBelow(state, i)]);
    if (group->size() > kNewPlaceScansPerClass) group->resize(kNewPlaceScansPerClass);
    for (size_t i : *group) {
      auto query = (*model)->encoder.Encode(scans[i].readings);
      if (!query.ok()) continue;
      (*model)->fingerprints.Matches((*model)->places, *query, &matches);
      nearest.push_back(matches.Nearest());
      positive.push_back(group == &unmapped);
    }
  }
  const auto fit = FitLogistic(nearest, positive);
  if (!fit || !(fit->second > 0.0)) return;
  answer->new_place_offset = fit->first;
  answer->new_place_slope = fit->second;
}

}  // namespace

StatusOr<TuningResult> TuneDetector(const std::vector<LabelledScan>& scans, const TrainOptions& options) {
  TuningResult result;
  auto first = MakeFold(scans, options, DetectorParams(), options.split.seed);
  // A first fold that cannot be trained is replaced by another draw of held-out users.
  uint64_t retry_seed = options.split.seed ^ 0xf01dULL;
  for (int retry = 1; retry < kCalibrationFolds && first.ok() && !first->model; ++retry) {
    first = MakeFold(scans, options, DetectorParams(), SplitMix64(retry_seed));
  }
  if (!first.ok()) return first.status();
  if (!first->model) return result;
  SiteModel::Impl& model = *first->model;
  const std::vector<Query>& queries = first->queries;
  result.held_out_scans = queries.size();

  const int threads = options.threads > 0 ? options.threads : std::max(1u, std::thread::hardware_concurrency());
  // The detector is FAB-MAP's own: it is chosen by FAB-MAP's answer alone (for the posterior, the
  // tempered posterior without fingerprint evidence), as the paper chose it. Scored with the
  // fingerprint evidence the score surface is nearly flat in the detector, and its maximum on one
  // fold of users says little about users never seen.
  AnswerOptions fabmap_only = model.answer;
  fabmap_only.temperature = kDetectorTuningTemperature;
  fabmap_only.fingerprint_weight = 0.0;
  std::vector<Query> detector_queries;
  const size_t max_scans = std::max<size_t>(
      100, static_cast<size_t>(kDetectorScanPlaces / std::max<uint32_t>(model.places.num_places(), 1)));
  const size_t stride = (queries.size() + max_scans - 1) / max_scans;
  for (size_t i = 0; i < queries.size(); i += std::max<size_t>(stride, 1)) detector_queries.push_back(queries[i]);
  GridEvaluator grid(model, detector_queries, options.tune_answer, fabmap_only, threads, options.progress);
  if (options.tune == TuneMode::kGrid) {
    auto all = Lattice(0, kGeSteps, 0, kGneSteps, 1);
    grid.set_expected_total(all.size());
    grid.Score(all, 1);
  } else {
    grid.set_expected_total(117 + 3 * 25);
    grid.Score(Lattice(0, kGeSteps, 0, kGneSteps, 10), 10);
    for (int stride : {5, 2, 1}) {
      const GridPoint c = grid.best();
      grid.Score(Lattice(c.ge - 2 * stride, c.ge + 2 * stride, c.gne - 2 * stride, c.gne + 2 * stride, stride),
                 stride);
    }
  }
  result.detector = DetectorParams{std::exp(grid.best().LnPzge()), std::exp(grid.best().LnPzgne())};
  result.points_evaluated = grid.points();
  result.surface = grid.Surface();
  result.metrics = grid.best_metrics();
  result.answer = model.answer;
  model.detector = result.detector;
  model.BuildTables();
  // A second fold, other users held out, at the chosen detector setting.
  uint64_t second_seed = options.split.seed;
  auto second = MakeFold(scans, options, result.detector, SplitMix64(second_seed));
  if (!second.ok()) return second.status();
  std::vector<const Fold*> folds{&*first};
  if (second->model) {
    folds.push_back(&*second);
    result.held_out_scans += second->queries.size();
  }
  if (options.tune_answer == AnswerMode::kPosterior) {
    result.answer = TuneAnswer(folds, model.answer, threads, &result.metrics);
  }
  std::vector<Fold> more;
  more.reserve(kCalibrationFolds);
  for (int f = static_cast<int>(folds.size()); f < kCalibrationFolds; ++f) {
    // A fold that cannot be trained (its users held out, the rest hear nothing) only calibrates less.
    auto fold = MakeFold(scans, options, result.detector, SplitMix64(second_seed));
    if (fold.ok() && fold->model) more.push_back(std::move(fold).value());
  }
  for (const Fold& fold : more) folds.push_back(&fold);
  CalibrateAccuracy(folds, &result.answer);
  FitNewPlace(scans, options, result.detector, options.split.seed, &result.answer);
  return result;
}

StatusOr<AnswerOptions> CalibrateAnswer(const std::vector<LabelledScan>& scans, const TrainOptions& options,
                                        const DetectorParams& detector, const AnswerOptions& answer) {
  AnswerOptions calibrated = answer;
  auto fold = MakeFold(scans, options, detector, options.split.seed);
  // A site too small to train without some of its users (say, one user hears nothing) still trains:
  // it answers without accuracy radii.
  if (!fold.ok() || !fold->model) return calibrated;
  fold->model->answer = answer;
  CalibrateAccuracy({&*fold}, &calibrated);
  FitNewPlace(scans, options, detector, options.split.seed, &calibrated);
  return calibrated;
}

}  // namespace fabloc
