// SiteRegistry: which model serves each site, and what each site is doing (serving, training, failed).
//
// Each site maps to an immutable ServedModel behind a shared pointer. A retrain builds the new model
// beside the old one and Install() swaps the pointer; requests that already hold the old handle
// finish on it, and its memory goes the moment the last of them drops the handle. No request ever
// sees a half-built model.
//
// The registry is also where the check-then-act steps of the site lifecycle become atomic: a
// training (BeginTraining) and a deletion (BeginDelete) of one site exclude each other, and a
// model is only ever replaced by a newer version (InstallIfNewer), whoever installs it: a training
// of this process (server/training_lease.h) or the directory watcher.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "core/site_model.h"
#include "core/status.h"
#include "server/thread_annotations.h"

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

  // Install, unless the site already serves `version` or a newer one (versions compare as
  // numbers), or is being deleted, or - with `unless_removed_since` - any site was removed since
  // removals() returned that count (a model loaded before a deletion must not bring the site back).
  // True when installed.
  bool InstallIfNewer(const std::string& site, std::shared_ptr<const SiteModel> model,
                      const std::string& version,
                      std::optional<uint64_t> unless_removed_since = std::nullopt);

  // How many times a site was removed (Remove, EndDelete) so far.
  uint64_t removals() const;

  // Marks `site` (created when new, in state TRAINING) as training. With `blocks_readiness`, the
  // server reports not ready until the site serves (see SiteSnapshot::blocks_readiness).
  // Errors: ABORTED (reason SITE_TRAINING) when a training of `site` is already running;
  // FAILED_PRECONDITION (reason SITE_DELETING) while it is being deleted.
  Status BeginTraining(const std::string& site, bool blocks_readiness = false);

  // Ends the training BeginTraining started; an error `outcome` is recorded. A site left without
  // a model stays listed (FAILED) when `keep_failed` is set and is dropped otherwise.
  void EndTraining(const std::string& site, const Status& outcome, bool keep_failed);

  // Records a load failure for `site` (created when new; FAILED unless a model serves).
  void RecordFailure(const std::string& site, const std::string& error);

  // Unloads `site`. Errors: NOT_FOUND when unknown; FAILED_PRECONDITION while it trains.
  Status Remove(const std::string& site);

  // Starts deleting `site`, known here or not (it may exist on disk only): until EndDelete no
  // training of it starts and no model of it is installed. Errors: FAILED_PRECONDITION (reason
  // SITE_TRAINING) while it trains, ABORTED (reason SITE_DELETING) while another delete runs.
  Status BeginDelete(const std::string& site);
  // Ends the deletion BeginDelete started; with `removed`, the site is unloaded.
  void EndDelete(const std::string& site, bool removed);

  std::optional<SiteSnapshot> Get(std::string_view site) const;
  // Every site, sorted by name.
  std::vector<SiteSnapshot> List() const;

  // Called after every change of a site's state or model, outside the lock, on the thread that
  // made it (the server keeps gRPC health in step with readiness through it). Set it before the
  // registry is shared.
  void SetChangeListener(std::function<void()> listener) { listener_ = std::move(listener); }

 private:
  struct Entry {
    ModelHandle served;
    bool training = false;
    bool blocks_readiness = false;
    std::string error;
  };
  static SiteSnapshot Snapshot(const std::string& name, const Entry& entry);
  // Stores `served` as the site's model; returns the previous one, to be released after the lock.
  Status MarkTraining(const std::string& site, bool blocks_readiness) FABLOC_EXCLUDES(mu_);
  ModelHandle SwapLocked(const std::string& site, ModelHandle served) FABLOC_REQUIRES(mu_);
  void Changed() const FABLOC_EXCLUDES(mu_) {
    if (listener_) listener_();
  }

  std::function<void()> listener_;  // set before the registry is shared

  mutable Mutex mu_;
  std::map<std::string, Entry, std::less<>> sites_ FABLOC_GUARDED_BY(mu_);
  std::set<std::string, std::less<>> deleting_ FABLOC_GUARDED_BY(mu_);
  uint64_t removals_ FABLOC_GUARDED_BY(mu_) = 0;
};

// The number of a version ("000012" -> 12; 0 for anything else).
uint64_t VersionNumber(std::string_view version);

}  // namespace fabloc::server
