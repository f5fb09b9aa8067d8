// SiteModel: one site's trained FAB-MAP model, the unit the server holds, saves and serves.
//
// A SiteModel bundles the vocabulary and thermometer bins, the Chow-Liu tree, the place database,
// the detector parameters and the precomputed tables of the fast engine. It is built once (Train or
// Deserialize) and never changes afterwards: share it as std::shared_ptr<const SiteModel>.
// Thread-safe: every method is const and may be called from any number of threads at once.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/features.h"
#include "core/scan.h"
#include "core/status.h"
#include "core/training_split.h"

namespace fabloc {

// FAB-MAP's detector model: PzGe = p(z=1 | e=1), PzGne = p(z=1 | e=0).
struct DetectorParams {
  double pzge = 0.3135;
  double pzgne = 0.0004;
  Status Validate() const;  // both in (0, 1), pzgne < pzge
};

// How the answer is drawn from the posterior over places.
enum class AnswerMode {
  kTop1,       // the paper's answer: the single most probable place
  kPosterior,  // tempered posterior x fingerprint evidence: building by fingerprint vote, then the
               // floor with the most weight, position averaged over its best places (answer.h)
};

// Which inference engine evaluates the likelihoods. Both compute the same numbers.
enum class EngineKind {
  kFast,       // inverted index over the features a query (or its tree parents) sets
  kReference,  // every feature of every place, straight from the model's definition
};

// How PzGe and PzGne are chosen when TrainOptions::detector is unset.
enum class TuneMode {
  kFast,  // coarse grid, then finer grids around the best cell
  kGrid,  // the paper's full grid: ln PzGe -0.01..-4, ln PzGne -2..-8, step 0.05
};

// Progress of a long step: stage name, units done, units in all. Called from the training thread.
using ProgressFn = std::function<void(const std::string& stage, size_t done, size_t total)>;

struct TrainOptions {
  BinOptions bins;
  SplitOptions split;
  // When unset, PzGe and PzGne are tuned on training users held out (by USERID, else PHONEID).
  std::optional<DetectorParams> detector;
  TuneMode tune = TuneMode::kFast;
  AnswerMode tune_answer = AnswerMode::kPosterior;  // the answer mode tuning scores
  double new_place_prior = 0.1;  // prior probability of the "new place" hypothesis
  int threads = 0;               // 0 = every core
  ProgressFn progress;           // optional
  // The training time stamp stored in the model; unset = now. Fixing it makes a seed reproduce the
  // model file byte for byte.
  std::optional<int64_t> trained_at_unix_ms;
};

struct LocalizeOptions {
  AnswerMode answer = AnswerMode::kPosterior;
  EngineKind engine = EngineKind::kFast;
  int top_k = 0;  // matches to return (0 = none); capped at the number of places
};

struct PlaceMatch {
  uint32_t place_id = 0;
  double probability = 0.0;     // posterior over known places (sums to 1 over all places)
  double log_likelihood = 0.0;  // log p(Z | place)
  Location location;
};

struct LocalizeResult {
  Location location;
  double confidence = 0.0;             // posterior mass of the answered building and floor
  double new_place_probability = 0.0;  // posterior of the "new place" hypothesis
  // Radius (m) around `location` holding the true position 68 % of the time, calibrated on held-out
  // training scans; 0 when the model carries no calibration (files before format version 3).
  double accuracy_m = 0.0;
  // The posterior answer with fingerprint evidence: the answered floor's share of its building's
  // weight, and the next heaviest floor of that building with its share (0 when none), which the
  // raw-RSSI kNN floor vote weighs against kNN's (knn_floor_vote.h). 0 for other answers.
  double floor_share = 0.0;
  int32_t runner_up_floor = 0;
  double runner_up_share = 0.0;
  // The raw-RSSI kNN floor vote took kNN's floor over the answer's own (knn_floor_vote.h). The
  // tracked posterior weighs FAB-MAP's evidence only, so a tracked answer keeps such a scan's answer.
  bool floor_from_knn_vote = false;
  std::vector<PlaceMatch> matches;     // best first, LocalizeOptions::top_k of them
  int32_t unknown_bssids = 0;
  int32_t known_readings = 0;
};

// One detector setting tuning scored on its held-out scans: a cell of the tuning surface (the
// paper's figure of the score over ln PzGe x ln PzGne).
struct TuningPoint {
  double ln_pzge = 0.0;
  double ln_pzgne = 0.0;
  double spacing = 0.0;  // the lattice step (in ln units) of the search pass that scored it
  double score = 0.0;    // building and floor right, FAB-MAP's own answer
  double e_d_m = 0.0;    // mean 2D error of those
};

// Facts about a trained model, for listings and metrics.
struct ModelInfo {
  uint32_t places = 0;
  uint32_t access_points = 0;
  uint32_t features = 0;
  uint32_t tree_edges = 0;
  uint32_t training_scans = 0;
  BinOptions bins;
  DetectorParams detector;
  bool tuned = false;
  uint64_t seed = 0;
  int64_t trained_at_unix_ms = 0;
  double train_seconds = 0.0;  // not stored in model files
  // Every setting tuning scored (empty when the detector was given or the model was loaded from a
  // file: not stored in model files).
  std::vector<TuningPoint> tuning_surface;
};

class SiteModel {
 public:
  // Trains with the paper's protocol. Needs at least two scans that hear a known access point.
  static StatusOr<std::shared_ptr<const SiteModel>> Train(const std::vector<LabelledScan>& scans,
                                                          const TrainOptions& options);

  // The versioned binary model format (docs/model-format.md). Deserialize rejects truncated or
  // corrupted bytes with DATA_LOSS naming `source_name`.
  std::string Serialize() const;
  static StatusOr<std::shared_ptr<const SiteModel>> Deserialize(std::string_view bytes,
                                                                std::string_view source_name);

  // Locates one scan. Errors: INVALID_ARGUMENT for NaN/Inf RSSI or a duplicate BSSID.
  // A scan with no known BSSID is answered (with new_place_probability near 1), not refused.
  StatusOr<LocalizeResult> Localize(const std::vector<Reading>& readings,
                                    const LocalizeOptions& options) const;

  // The same model with other detector parameters (tables recomputed, places shared). The accuracy
  // radii stay those calibrated at training (recalibrating needs the training scans).
  std::shared_ptr<const SiteModel> WithDetector(const DetectorParams& detector) const;

  const ModelInfo& info() const;
  const FeatureEncoder& encoder() const;
  // The known places' locations, indexed by PlaceMatch::place_id.
  const std::vector<Location>& place_locations() const;
  // Resident bytes of this model (tables, places, tree, vocabulary).
  size_t MemoryBytes() const;

  ~SiteModel();

  struct Impl;  // defined in the .cc files of core/; opaque to users
  explicit SiteModel(std::shared_ptr<const Impl> impl);
  const Impl& impl() const { return *impl_; }

 private:
  std::shared_ptr<const Impl> impl_;
};

// Writes `bytes` to `path` atomically: a temporary file beside it, fsync, rename, fsync of the
// directory. A crash at any point leaves either the old file or the complete new one.
Status WriteFileAtomically(const std::string& path, std::string_view bytes);

// The model file format this build writes, and the newest it reads: a replica of an older build
// cannot load a model a newer one stored (docs/model-format.md).
uint32_t ModelFileFormat();

// Convenience: Serialize + WriteFileAtomically, and ReadMaybeGzipFile-free raw read + Deserialize.
Status SaveModelFile(const SiteModel& model, const std::string& path);
StatusOr<std::shared_ptr<const SiteModel>> LoadModelFile(const std::string& path);

}  // namespace fabloc
