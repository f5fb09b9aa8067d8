// Training and querying a SiteModel; see site_model.h. Tuning lives in tuning.cc and the file
// format in model_file.cc.
#include "core/site_model.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/knn_gain_offset.h"
#include "core/query_scratch.h"
#include "core/site_model_impl.h"
#include "core/track_fitting.h"
#include "core/track_headings.h"
#include "core/track_token.h"
#include "core/tuning.h"

namespace fabloc {

Status DetectorParams::Validate() const {
  if (!(pzge > 0.0 && pzge < 1.0)) return Status::InvalidArgument("pzge must be in (0, 1), got " + std::to_string(pzge));
  if (!(pzgne > 0.0 && pzgne < 1.0)) return Status::InvalidArgument("pzgne must be in (0, 1), got " + std::to_string(pzgne));
  if (!(pzgne < pzge)) {
    return Status::InvalidArgument("pzgne (" + std::to_string(pzgne) + ") must be below pzge (" +
                                   std::to_string(pzge) + ")");
  }
  return Status::Ok();
}

void SiteModel::Impl::BuildChildren() {
  const size_t m = tree.num_features();
  child_offsets.assign(m + 1, 0);
  for (size_t i = 0; i < m; ++i) {
    if (tree.parent[i] >= 0) ++child_offsets[tree.parent[i] + 1];
  }
  for (size_t i = 0; i < m; ++i) child_offsets[i + 1] += child_offsets[i];
  children.resize(child_offsets[m]);
  std::vector<uint32_t> cursor(child_offsets.begin(), child_offsets.end() - 1);
  for (size_t i = 0; i < m; ++i) {
    if (tree.parent[i] >= 0) children[cursor[tree.parent[i]]++] = static_cast<uint32_t>(i);
  }
}

void SiteModel::Impl::ApplyRawKnn(const std::vector<Reading>& readings, AnswerMode mode, const AnswerOptions& options,
                                  LocalizeResult* result) const {
  if (!knn || !TakesRawKnnAnswer(mode, options)) return;
  auto nearest = LocalizeAtBestOffset(*knn, readings, options.knn_offset_range_db);
  if (nearest.ok()) ApplyKnnAnswer(*nearest, options, result);
}

bool SiteModel::Impl::TakesRawKnnAnswer(AnswerMode mode, const AnswerOptions& options) {
  return mode == AnswerMode::kPosterior && options.fingerprint_weight > 0.0 && UsesRawKnn(options);
}

void SiteModel::Impl::BuildTables() {
  tables = LikelihoodTables(tree, detector, places, encoder.bins_per_ap());
}

void SiteModel::Impl::BuildFingerprints() {
  fingerprints = PlaceFingerprints(places, encoder.bins());
  ap_places = AccessPointPlaces(places);
  areas = PlacesByArea(places);
}

void SiteModel::Impl::AnswerDistances(const EncodedScan& query, AnswerMode mode, const AnswerOptions& options,
                                      std::vector<double>* out) const {
  if (mode != AnswerMode::kPosterior || !(options.fingerprint_weight > 0.0)) {
    out->clear();
    return;
  }
  fingerprints.Distances(places, query, out);
}

const FingerprintMatches* SiteModel::Impl::AnswerMatches(const EncodedScan& query, AnswerMode mode,
                                                         const AnswerOptions& options,
                                                         FingerprintMatches* out) const {
  if (mode != AnswerMode::kPosterior || !(options.fingerprint_weight > 0.0)) return nullptr;
  fingerprints.Matches(places, query, out);
  return out;
}

const FingerprintMatches* SiteModel::Impl::FastEvidence(const EncodedScan& query, AnswerMode mode,
                                                        const AnswerOptions& options, std::vector<double>* ll,
                                                        FingerprintMatches* matches) const {
  const bool used = mode == AnswerMode::kPosterior && options.fingerprint_weight > 0.0;
  FastLogLikelihoods(*this, query, ll, used ? matches : nullptr);
  return used ? matches : nullptr;
}

StatusOr<std::vector<EncodedScan>> EncodeScans(const FeatureEncoder& encoder,
                                               const std::vector<LabelledScan>& scans) {
  std::vector<EncodedScan> encoded;
  encoded.reserve(scans.size());
  for (size_t i = 0; i < scans.size(); ++i) {
    auto scan = encoder.Encode(scans[i].readings);
    if (!scan.ok()) return scan.status().WithContext("scans[" + std::to_string(i) + "]");
    encoded.push_back(std::move(scan).value());
  }
  return encoded;
}

StatusOr<std::shared_ptr<SiteModel::Impl>> BuildModelImpl(const std::vector<LabelledScan>& scans,
                                                          const TrainOptions& options,
                                                          const DetectorParams& detector) {
  FABLOC_RETURN_IF_ERROR(options.bins.Validate());
  FABLOC_RETURN_IF_ERROR(detector.Validate());
  if (options.split.places_per_cluster < 1) {
    return Status::InvalidArgument("places_per_cluster must be at least 1");
  }
  auto start = std::chrono::steady_clock::now();
  auto impl = std::make_shared<SiteModel::Impl>();
  impl->encoder = FeatureEncoder(VocabularyFromScans(scans), options.bins);
  if (impl->encoder.vocabulary().size() == 0) {
    return Status::InvalidArgument("training scans hear no access point at all");
  }
  auto encoded = EncodeScans(impl->encoder, scans);
  if (!encoded.ok()) return encoded.status();
  size_t heard = 0;
  for (const EncodedScan& e : *encoded) heard += !e.levels.empty();
  if (heard < 2) return Status::InvalidArgument("training needs at least two scans that hear an access point");

  if (options.progress) options.progress("clustering", 0, 1);
  TrainingSplit split = SplitForTraining(scans, options.split);
  std::vector<std::vector<uint32_t>> environment;
  std::vector<EncodedScan> samples;
  std::vector<Location> sample_locations;
  sample_locations.reserve(split.environment.size());
  for (size_t i : split.environment) {
    environment.push_back(impl->encoder.SetFeatures((*encoded)[i]));
    samples.push_back((*encoded)[i]);
    sample_locations.push_back(scans[i].location);
  }
  if (options.progress) options.progress("chow-liu", 0, 1);
  ChowLiuOptions cl;
  cl.threads = options.threads;
  auto tree = LearnChowLiuTree(environment, static_cast<uint32_t>(impl->encoder.num_features()), cl);
  if (!tree.ok()) return tree.status();
  impl->tree = std::move(tree).value();
  impl->BuildChildren();

  std::vector<EncodedScan> place_scans;
  std::vector<Location> locations;
  const std::vector<float> headings = ScanHeadings(scans);
  // The model's own arrays at their exact sizes, as a loaded model's are (PlaceDatabase::Build too).
  locations.reserve(split.places.size());
  impl->place_headings.reserve(split.places.size());
  for (size_t i : split.places) {
    place_scans.push_back((*encoded)[i]);
    locations.push_back(scans[i].location);
    impl->place_headings.push_back(headings[i]);
  }
  if (std::none_of(impl->place_headings.begin(), impl->place_headings.end(), HasHeading)) impl->place_headings = {};
  impl->walked_network = WalkedNetwork::FromWalks(scans);
  impl->places = PlaceDatabase::Build(place_scans, std::move(locations), samples,
                                      static_cast<uint32_t>(impl->encoder.vocabulary().size()),
                                      std::move(sample_locations));
  impl->detector = detector;
  impl->answer.new_place_prior = options.new_place_prior;
  impl->BuildTables();
  impl->BuildFingerprints();
  impl->knn_scans = KnnScans::From(scans, impl->encoder.vocabulary());
  auto knn = impl->knn_scans.BuildLocalizer(impl->encoder.vocabulary());
  if (!knn.ok()) return knn.status();
  impl->knn = std::move(knn).value();
  if (options.progress) options.progress("chow-liu", 1, 1);

  ModelInfo& info = impl->info;
  info.places = impl->places.num_places();
  info.access_points = static_cast<uint32_t>(impl->encoder.vocabulary().size());
  info.features = static_cast<uint32_t>(impl->encoder.num_features());
  info.tree_edges = impl->tree.num_edges;
  info.training_scans = static_cast<uint32_t>(scans.size());
  info.bins = options.bins;
  info.detector = detector;
  info.seed = options.split.seed;
  info.trained_at_unix_ms = options.trained_at_unix_ms.value_or(
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
  info.train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return impl;
}

StatusOr<std::shared_ptr<const SiteModel>> SiteModel::Train(const std::vector<LabelledScan>& scans,
                                                            const TrainOptions& options) {
  auto start = std::chrono::steady_clock::now();
  DetectorParams detector;
  AnswerOptions answer;
  answer.new_place_prior = options.new_place_prior;
  bool tuned = false;
  std::vector<TuningPoint> surface;
  if (options.detector) {
    detector = *options.detector;
  } else {
    auto tuning = TuneDetector(scans, options);
    if (!tuning.ok()) return tuning.status();
    detector = tuning->detector;
    answer = tuning->answer;
    answer.new_place_prior = options.new_place_prior;
    tuned = true;
    surface = std::move(tuning->surface);
  }
  auto impl = BuildModelImpl(scans, options, detector);
  if (!impl.ok()) return impl.status();
  if (!tuned) {
    // After the full build, so that a bad scan is named by its index in `scans`.
    auto calibrated = CalibrateAnswer(scans, options, detector, answer);
    if (!calibrated.ok()) return calibrated.status();
    answer = std::move(calibrated).value();
  }
  (*impl)->answer = answer;
  if (!UsesRawKnn(answer)) {
    // An answer without the kNN share or floor vote keeps no kNN database (its model file stores none either).
    (*impl)->knn_scans = KnnScans();
    (*impl)->knn.reset();
  }
  (*impl)->info.tuned = tuned;
  (*impl)->info.tuning_surface = std::move(surface);
  if (options.progress) options.progress("tracking", 0, 1);
  auto track = FitTrackParams(scans, options, detector, answer);
  if (!track.ok()) return track.status();
  (*impl)->track = track->params;
  if (options.progress) options.progress("tracking", 1, 1);
  (*impl)->track_key = TrackKeyOf(SiteModel(*impl).Serialize());
  (*impl)->info.train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return std::shared_ptr<const SiteModel>(std::make_shared<SiteModel>(std::move(impl).value()));
}

SiteModel::SiteModel(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}
SiteModel::~SiteModel() = default;

const ModelInfo& SiteModel::info() const { return impl_->info; }
const FeatureEncoder& SiteModel::encoder() const { return impl_->encoder; }
const std::vector<Location>& SiteModel::place_locations() const { return impl_->places.locations(); }

StatusOr<LocalizeResult> SiteModel::Localize(const std::vector<Reading>& readings,
                                             const LocalizeOptions& options) const {
  if (options.top_k < 0) return Status::InvalidArgument("top_k must not be negative");
  QueryScratchLease lease;
  auto query = impl_->encoder.Encode(readings);
  if (!query.ok()) return query.status();
  static const QueryScratch<std::vector<double>> log_likelihoods_slot;
  std::vector<double>& log_likelihoods = log_likelihoods_slot.Get();
  LocalizeResult result;
  // The reference engine answers with the plain MakeAnswer over every place, the fast one with its
  // sparse twin: two independent paths that tests and benchmarks hold to the same answers. The
  // default answer takes the sparse engine's likelihoods, whose cost does not grow with the site.
  if (options.engine == EngineKind::kReference) {
    static const QueryScratch<std::vector<double>> distances_slot;
    std::vector<double>& distances = distances_slot.Get();
    ReferenceLogLikelihoods(*impl_, *query, &log_likelihoods);
    impl_->AnswerDistances(*query, options.answer, impl_->answer, &distances);
    result = MakeAnswer(impl_->places, log_likelihoods, distances, options.answer, impl_->answer, options.top_k);
  } else if (SparseAnswerApplies(options.answer, impl_->answer, options.top_k)) {
    static const QueryScratch<SparseLikelihoods> sparse_slot;
    SparseLikelihoods& sparse = sparse_slot.Get();
    FastSparseLikelihoods(*impl_, *query, &sparse);
    result = MakeSparseAnswer(impl_->places, sparse, impl_->answer);
  } else {
    static const QueryScratch<FingerprintMatches> matches_slot;
    FingerprintMatches& matches = matches_slot.Get();
    const FingerprintMatches* used = impl_->FastEvidence(*query, options.answer, impl_->answer, &log_likelihoods, &matches);
    result = MakeFastAnswer(impl_->places, log_likelihoods, used, options.answer, impl_->answer, options.top_k);
  }
  impl_->ApplyRawKnn(readings, options.answer, impl_->answer, &result);
  result.unknown_bssids = query->unknown_bssids;
  result.known_readings = query->known_readings;
  return result;
}

std::shared_ptr<const SiteModel> SiteModel::WithDetector(const DetectorParams& detector) const {
  auto impl = std::make_shared<Impl>(*impl_);
  impl->detector = detector;
  impl->info.detector = detector;
  impl->BuildTables();
  return std::make_shared<SiteModel>(std::move(impl));
}

size_t SiteModel::MemoryBytes() const {
  const Impl& m = *impl_;
  size_t bytes = sizeof(Impl) + m.places.MemoryBytes() + m.tables.MemoryBytes() + m.fingerprints.MemoryBytes() +
                  m.ap_places.MemoryBytes() + m.areas.MemoryBytes() + m.knn_scans.MemoryBytes() +
                  (m.knn ? m.knn->MemoryBytes() : 0);
  bytes += (m.tree.parent.capacity() * sizeof(int32_t)) +
           (m.tree.marginal.capacity() + m.tree.given_parent_off.capacity() + m.tree.given_parent_on.capacity()) *
               sizeof(double);
  bytes += (m.child_offsets.capacity() + m.children.capacity()) * sizeof(uint32_t);
  bytes += m.place_headings.capacity() * sizeof(float) + m.walked_network.MemoryBytes();
  bytes += m.encoder.vocabulary().MemoryBytes();
  return bytes;
}

}  // namespace fabloc
