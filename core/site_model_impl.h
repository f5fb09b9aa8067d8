// The inside of a SiteModel, shared by the files of core/ that build, save, load and query it.
// Not a public header: users of core/ see only site_model.h.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/access_point_places.h"
#include "core/answer.h"
#include "core/chow_liu.h"
#include "core/features.h"
#include "core/knn_position.h"
#include "core/fingerprint_distance.h"
#include "core/likelihood_tables.h"
#include "core/place_database.h"
#include "core/places_by_area.h"
#include "core/site_model.h"
#include "core/sparse_likelihoods.h"
#include "core/track_filter.h"
#include "core/walked_network.h"

namespace fabloc {

struct SiteModel::Impl {
  FeatureEncoder encoder{Vocabulary(), BinOptions()};
  ChowLiuTree tree;
  std::vector<uint32_t> child_offsets;  // children of feature i: children[child_offsets[i] ..]
  std::vector<uint32_t> children;
  PlaceDatabase places;
  DetectorParams detector;
  AnswerOptions answer;
  LikelihoodTables tables;
  PlaceFingerprints fingerprints;
  AccessPointPlaces ap_places;  // the places of each access point's postings, as bitmap words
  PlacesByArea areas;
  ModelInfo info;
  TrackParams track;      // the tracking filter's parameters (track_fitting.h)
  // Each place's walking direction when it was surveyed (track_headings.h), or empty (not walked,
  // or an older model file).
  std::vector<float> place_headings;
  // The paths the training walks took (walked_network.h), or empty (not walked, or a file before
  // format 11, until its filter is fitted again).
  WalkedNetwork walked_network;
  // The training scans' raw readings and the kNN database over them (knn_position.h); null `knn`
  // for files before format version 7, which answer without the kNN share.
  KnnScans knn_scans;
  std::shared_ptr<const KnnLocalizer> knn;
  std::string track_key;  // the MAC key of this model's track tokens: a digest of its file bytes

  // Fills child_offsets/children from tree.parent.
  void BuildChildren();
  // The answer `result` of `readings` in `mode` with the raw-RSSI kNN answer applied (ApplyKnnAnswer,
  // knn_position.h: its floor vote, else options.raw_knn_share of its position; the kNN answer at
  // the scan's best RSSI shift, knn_gain_offset.h) when it is the posterior answer with fingerprint
  // evidence; unchanged otherwise, without a kNN database, when neither share nor weight is above
  // 0, or when kNN cannot answer the readings. Every path that answers a scan (Localize, tracking,
  // tuning) ends with it.
  void ApplyRawKnn(const std::vector<Reading>& readings, AnswerMode mode, const AnswerOptions& options,
                   LocalizeResult* result) const;
  // Whether an answer in `mode` with `options` takes the raw-RSSI kNN answer: the posterior answer
  // with fingerprint evidence and a kNN share or floor vote above 0 (UsesRawKnn). ApplyRawKnn and
  // tuning's scoring both ask it.
  static bool TakesRawKnnAnswer(AnswerMode mode, const AnswerOptions& options);
  // Recomputes `tables` for `detector`.
  void BuildTables();
  // Recomputes `fingerprints`, `ap_places` and `areas` from `places` (independent of the detector).
  void BuildFingerprints();
  // The fingerprint distances the posterior answer needs for `query`, or nothing (an empty `out`)
  // when `mode` and `options` do not use them.
  void AnswerDistances(const EncodedScan& query, AnswerMode mode, const AnswerOptions& options,
                       std::vector<double>* out) const;
  // The sparse form of the same evidence for MakeFastAnswer: null when not used, else `out`.
  const FingerprintMatches* AnswerMatches(const EncodedScan& query, AnswerMode mode, const AnswerOptions& options,
                                          FingerprintMatches* out) const;
  // The fast engine's likelihoods into `ll` and, in the same pass, what AnswerMatches gives.
  const FingerprintMatches* FastEvidence(const EncodedScan& query, AnswerMode mode, const AnswerOptions& options,
                                         std::vector<double>* ll, FingerprintMatches* matches) const;
};

// log p(Z | entry) for every database entry (places then samples), into `out` (resized).
void ReferenceLogLikelihoods(const SiteModel::Impl& model, const EncodedScan& query, std::vector<double>* out);
// The fast engine also fills `matches`, when given, with model.fingerprints.Matches(query) (bit for
// bit), summed in the same pass over the postings; the likelihoods are the same either way.
void FastLogLikelihoods(const SiteModel::Impl& model, const EncodedScan& query, std::vector<double>* out,
                        FingerprintMatches* matches = nullptr);
// The same likelihoods of the places (not the samples) in sparse form (sparse_likelihoods.h), with
// the fingerprint matches: `out->matched` is what FastLogLikelihoods gives as `matches`, and every
// log-likelihood it holds or implies is FastLogLikelihoods' bit for bit.
void FastSparseLikelihoods(const SiteModel::Impl& model, const EncodedScan& query, SparseLikelihoods* out);

}  // namespace fabloc

namespace fabloc {

// Builds a model from scans with the paper's protocol and fixed detector parameters (no tuning).
StatusOr<std::shared_ptr<SiteModel::Impl>> BuildModelImpl(const std::vector<LabelledScan>& scans,
                                                          const TrainOptions& options,
                                                          const DetectorParams& detector);

// Encodes a whole training set, naming the first bad scan on error.
StatusOr<std::vector<EncodedScan>> EncodeScans(const FeatureEncoder& encoder,
                                               const std::vector<LabelledScan>& scans);

}  // namespace fabloc
