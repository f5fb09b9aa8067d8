// From log-likelihoods over places to a location answer (top-1 or posterior), new-place
// probability and top-k matches.
//
// The FAB-MAP posterior over places is very peaked (its features are far from independent given
// the tree), so the posterior answer tempers it and weighs it with the fingerprint evidence of the
// field's kNN baseline (fingerprint_distance.h), as a product of two experts:
//   w(L) = exp(temperature * log p(Z|L) - fingerprint_weight * sorensen(Z, L)).
// With fingerprint_weight > 0 the building is the kNN-style vote of the 11 places nearest in
// fingerprint distance (the most robust building decision); the floor is the one with the most
// weight w within that building. The position is the mean of that floor's `position_places`
// heaviest places, weighted alike but with the sharper `position_temperature` in place of
// `temperature`. With `position_knn_blend` b > 0 the position moves that share of the way to the
// kNN baseline's own position, the mean of the voters on the answered floor weighted by
// 1 / distance: two estimates whose errors differ average to a better one, and the site's
// held-out users choose b. SiteModel::Localize then applies the raw-RSSI kNN answer
// (knn_position.h), which needs the scan's raw readings. fingerprint_weight = 0 is the tempered
// FAB-MAP posterior alone, building included.
//
// The new-place probability: with fingerprint evidence and a fitted slope, a logistic function of
// the nearest place's fingerprint distance d, logit = new_place_offset + new_place_slope * d +
// logit(new_place_prior), fitted per site on a training floor left out of a model (tuning.h): a
// scan taken where no place was surveyed is far in fingerprint distance from every place, whatever
// its FAB-MAP likelihoods. Otherwise (top-1, FAB-MAP alone, older model files) FAB-MAP's own
// new-place hypothesis, the samples held apart from the places.
#pragma once

#include <vector>

#include "core/accuracy_calibration.h"
#include "core/fingerprint_distance.h"
#include "core/place_database.h"
#include "core/site_model.h"
#include "core/sparse_likelihoods.h"

namespace fabloc {

// The defaults are where tuning starts; training fits the decision and position settings per site
// on held-out training users (tuning.h).
struct AnswerOptions {
  double temperature = 0.005;  // of the building (without a vote) and floor decision
  int position_places = 8;
  double new_place_prior = 0.1;
  // Samples taken on the best place's floor within this radius (m) are left out of the new-place
  // hypothesis (answer.cc); 0 keeps every sample.
  double new_place_exclusion_m = 10.0;
  double fingerprint_weight = 20.0;
  double position_temperature = 0.05;
  // Share of the position taken from the voters' kNN position, in [0, 1]; 0 is the places' mean.
  double position_knn_blend = 0.0;
  // Share of the position taken from the kNN baseline's over every training scan's raw RSSI, when
  // that names the answered floor, in [0, 1] (knn_position.h). Applied by SiteModel::Impl::ApplyRawKnn,
  // which has the raw readings; the answer functions here never apply it.
  double raw_knn_share = 0.0;
  // Weight of the raw-RSSI kNN baseline's floor vote against the answer's own floor shares, in
  // [0, 1] (knn_floor_vote.h); 0 keeps the answer's floor. Applied with raw_knn_share.
  double knn_floor_weight = 0.0;
  // Range (dB) of the RSSI shifts the raw-RSSI kNN answer searches for the scan's phone gain
  // (knn_gain_offset.h), >= 0; 0 answers the readings as they are.
  double knn_offset_range_db = 0.0;
  // The new-place probability's logistic fit on the nearest fingerprint distance (above); a slope
  // of 0 is not fitted.
  double new_place_offset = 0.0;
  double new_place_slope = 0.0;
  // The accuracy radius of each answer mode, fitted on held-out training scans (tuning.h). The
  // posterior answer with fingerprint evidence looks its radius up in `nearest_accuracy` by the
  // fingerprint distance to the nearest place (FingerprintMatches::Nearest) when that is calibrated
  // (model format 9); otherwise, and for tracked answers (track_filter.h), in `accuracy` by the
  // weighted RMS distance of the places it averaged from the answered position. Top-1's has a single bin.
  AccuracyCalibration accuracy;
  AccuracyCalibration nearest_accuracy;
  AccuracyCalibration top1_accuracy;
};

// `log_likelihoods` has one entry per database entry (places, then samples); `distances` one per
// place (fingerprint_distance.h), or is empty when the answer should use FAB-MAP alone. When
// `spread_m` is given it receives the spread of the places the answer averaged, the key of
// AnswerOptions::accuracy (0 for top-1).
LocalizeResult MakeAnswer(const PlaceDatabase& places, const std::vector<double>& log_likelihoods,
                          const std::vector<double>& distances, AnswerMode mode, const AnswerOptions& options,
                          int top_k, double* spread_m = nullptr);

// The same answer (bit for bit) from the fingerprint distances of only the places sharing an
// access point with the query (`matches`; null when the answer should use FAB-MAP alone). Both run
// one answer tail (answer.cc): MakeAnswer's over every place, this one's over the matched places,
// which each step of the answer joins with just those others (at distance 1) that the matched ones
// do not prove too light for it. MakeAnswer stays the plain reference.
LocalizeResult MakeFastAnswer(const PlaceDatabase& places, const std::vector<double>& log_likelihoods,
                              const FingerprintMatches* matches, AnswerMode mode, const AnswerOptions& options,
                              int top_k, double* spread_m = nullptr);

// Whether MakeSparseAnswer gives the answer of `mode`, `options` and `top_k`: the default answer
// (posterior, fingerprint evidence, the fitted new-place probability), without top matches.
bool SparseAnswerApplies(AnswerMode mode, const AnswerOptions& options, int top_k);

// That answer, MakeFastAnswer's bit for bit, from the sparse engine's likelihoods
// (sparse_likelihoods.h): the same answer tail, which reaches the places the engine did not touch
// through their bound instead of a pass over every place, so its work does not grow with the site.
LocalizeResult MakeSparseAnswer(const PlaceDatabase& places, const SparseLikelihoods& log_likelihoods,
                                const AnswerOptions& options, double* spread_m = nullptr);

// One place's evidence from a query, as a log-weight (larger is more likely; only differences count).
struct PlaceEvidence {
  uint32_t place = 0;
  double log_weight = 0.0;
};

// The per-place evidence the posterior answer weighs a query's places with, for the `max_places`
// heaviest places, heaviest first (ties to the smaller place). The tracking filter (track_filter.h)
// takes its observation through this one function only, so how the answer weighs its evidence can
// change without touching the filter. `matches` as for MakeFastAnswer (null: FAB-MAP alone).
void CollectPlaceEvidence(const PlaceDatabase& places, const std::vector<double>& log_likelihoods,
                          const FingerprintMatches* matches, const AnswerOptions& options, size_t max_places,
                          std::vector<PlaceEvidence>* out);

}  // namespace fabloc
