// Fitting the tracking filter's parameters (track_filter.h) on a site's own training sequences.
//
// Whole users (or phones) are held out of the training scans (SplitByUserOrPhone), in several
// folds that each hold out others; for each fold a model is built from the rest with the site's
// detector and answer settings, and its held-out scans, cut into tracks (track_sequences.h), are
// replayed through the filter for every setting of a grid. The setting whose worst fold gains most
// (the lowest ratio of tracked to single-scan mean error), with every fold's building-and-floor
// score no lower than answering each scan alone, wins if that worst fold gains at least 1 %;
// otherwise the filter is switched off, so a site whose sequences are not walks, or whose users
// disagree on what helps, is answered scan by scan. Training data without sequences (no
// timestamps, or too few steps within the gap), or whose held-out folds cannot train a model,
// keeps the defaults. Where the training clocks are Unix times, a setting must also do no worse than
// single scans, on every fold, where the held-out walkers take turns: their scans as one sequence in
// time order, and their tracks two by two with aligned clocks. A log keyed by something several
// walkers share mixes them, and a filter that follows one walker into another's answers loses
// there. The chosen filter's tracked answers on those folds then calibrate its own accuracy radii
// (TrackParams::accuracy), in metres or as factors of the scan's own radius, whichever covers a fold
// left out of their fit closer to 68 % at worst.
#pragma once

#include <memory>
#include <vector>

#include "core/answer.h"
#include "core/site_model.h"
#include "core/track_filter.h"

namespace fabloc {

struct TrackFit {
  TrackParams params;
  bool fitted = false;  // false: too few held-out steps; params are the defaults
  size_t folds = 0;           // held-out folds replayed (each holding out other users)
  size_t held_out_steps = 0;  // over all folds
  double worst_fold_ratio = 1.0;  // the chosen setting's worst fold: tracked / single mean error
  double single_mean_error_m = 0.0, tracked_mean_error_m = 0.0;  // over all folds' held-out tracks
  double single_score = 0.0, tracked_score = 0.0;
  // The folds' held-out walkers taking turns (FitTrackParams): the steps of those sequences (0: no
  // Unix clocks, none made) and the chosen filter's worst of them, tracked / single mean error.
  size_t interleaved_steps = 0;
  double interleaved_worst_ratio = 1.0;
  // The held-out tracked answers params.accuracy was calibrated on (0: not calibrated), and how far
  // from 68 % the radii fitted without each fold covered it at worst, in metres and as factors of
  // the scan's own radius (TrackParams::accuracy_relative: the smaller wins; 1 = not tried).
  size_t tracked_radius_answers = 0;
  double tracked_radius_miss_m = 1.0, tracked_radius_miss_relative = 1.0;
};

StatusOr<TrackFit> FitTrackParams(const std::vector<LabelledScan>& scans, const TrainOptions& options,
                                  const DetectorParams& detector, const AnswerOptions& answer);

// `model` with its filter fitted again on `scans`, the data it was trained on, with its own seed,
// bins, detector and answer settings: the filter training it again would fit, without tuning it
// again (which costs far more). Its track tokens change key. `fit` (optional) receives the fit.
StatusOr<std::shared_ptr<const SiteModel>> RefitTrackFilter(const SiteModel& model,
                                                            const std::vector<LabelledScan>& scans,
                                                            TrackFit* fit = nullptr);

}  // namespace fabloc
