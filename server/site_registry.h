// SiteRegistry: which model serves each site, and what each site is doing (serving, training, failed).
//
// Each site maps to an immutable ServedModel behind a shared pointer. A retrain builds the new model
// beside the old one and Install() swaps the pointer; requests that already hold the old handle
// finish on it, and its memory goes the moment the last of them drops the handle. No request ever
// sees a half-built model.
#pragma once

#include <cstddef>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/site_model.h"
#include "core/status.h"

namespace fabloc::server {

// A loaded model and the stored version it came from ("000003"). Immutable.
struct ServedModel {
  std::shared_ptr<const SiteModel> model;
  std::string version;
  size_t memory_bytes = 0;  // model->MemoryBytes(), computed once
};

// Keeps a model alive while a request uses it. Hold it for one request only: a handle kept longer
// keeps a replaced model (and its memory) alive.
using ModelHandle = std::shared_ptr<const ServedModel>;

enum class SiteState {
  kServing,   // a model is loaded
  kTraining,  // no model yet; the first training is running
  kFailed,    // no model; loading or the first training failed (see error)
};

// "SERVING", "TRAINING" or "FAILED".
const char* SiteStateName(SiteState state);

// A copy of one site's entry at one moment.
struct SiteSnapshot {
  std::string name;
  SiteState state = SiteState::kFailed;
  bool retraining = false;  // training while a model serves
  // The server is not ready until this site serves: its first training runs at start (the
  // default site). A new site trained through the API does not hold readiness back.
  bool blocks_readiness = false;
  std::string error;        // the last load or training failure, empty when none
  ModelHandle served;       // null unless state == kServing
};

// Thread-safe. Every method holds the lock for a map lookup at most; models are destroyed outside it.
class SiteRegistry {
 public:
  // The serving model of `site`, or null when it has none.
  ModelHandle Find(std::string_view site) const;

  // Makes `model` (stored as `version`) the serving model of `site`, creating the site when new,
  // and clears its error. The previous model is released once its last request finishes.
  void Install(const std::string& site, std::shared_ptr<const SiteModel> model,
               const std::string& version);

  // Marks `site` (created when new, in state TRAINING) as training. With `blocks_readiness`, the
  // server reports not ready until the site serves (see SiteSnapshot::blocks_readiness).
  // Errors: ABORTED when a training of `site` is already running.
  Status BeginTraining(const std::string& site, bool blocks_readiness = false);

  // Ends the training BeginTraining started; an error `outcome` is recorded. A site left without
  // a model stays listed (FAILED) when `keep_failed` is set and is dropped otherwise.
  void EndTraining(const std::string& site, const Status& outcome, bool keep_failed);

  // Records a load failure for `site` (created when new; FAILED unless a model serves).
  void RecordFailure(const std::string& site, const std::string& error);

  // Unloads `site`. Errors: NOT_FOUND when unknown; FAILED_PRECONDITION while it trains.
  Status Remove(const std::string& site);

  std::optional<SiteSnapshot> Get(std::string_view site) const;
  // Every site, sorted by name.
  std::vector<SiteSnapshot> List() const;

 private:
  struct Entry {
    ModelHandle served;
    bool training = false;
    bool blocks_readiness = false;
    std::string error;
  };
  static SiteSnapshot Snapshot(const std::string& name, const Entry& entry);

  mutable std::mutex mu_;
  std::map<std::string, Entry, std::less<>> sites_;  // guarded by mu_
};

}  // namespace fabloc::server
