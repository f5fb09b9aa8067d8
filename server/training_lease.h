// TrainingLeases and TrainingLease: the whole life of one training as one object.
//
// A training is admitted (TrainingLeases::Admit) into a bounded set of places: `slots` trainings
// run at once and `queue` more wait their turn, in admission order; only when every place is taken
// is a training refused (RESOURCE_EXHAUSTED, reason TRAIN_QUEUE_FULL). The lease it gets owns, until
// it is destroyed:
//   - the site's training mark in the registry (a second training of the site is ABORTED, a delete
//     is refused, and the watcher leaves the site alone),
//   - its place in the queue and then its slot (AwaitSlot waits, honouring the client's deadline
//     and cancellation),
//   - the commit: the model is stored as the site's next version and served only if no newer
//     version serves by then (a replica's newer model, loaded by the watcher, is never replaced),
//   - the clean-up: whatever path it leaves by, the slot or place is given back and the site's
//     training mark ends, recording the failure when it did not commit.
// LocalizerService::Train and ::TrainDefaultSite both run on it.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <string>

#include "core/site_model.h"
#include "core/status.h"
#include "server/model_store.h"
#include "server/site_registry.h"
#include "server/thread_annotations.h"

namespace fabloc::server {

class TrainingLease;

// Thread-safe. The registry and store (null: models in memory only) must outlive it and every
// lease it gave out.
class TrainingLeases {
 public:
  using Clock = std::chrono::steady_clock;

  TrainingLeases(SiteRegistry* registry, const ModelStore* store, int slots, int queue);

  // Admits a training of `site`. `startup`: the default site's training at start, which holds
  // readiness back and leaves the site listed (FAILED) when it fails. Errors: ABORTED (reason
  // SITE_TRAINING) while the site trains or waits already; FAILED_PRECONDITION (SITE_DELETING)
  // while it is being deleted; RESOURCE_EXHAUSTED (TRAIN_QUEUE_FULL) when every place is taken.
  StatusOr<std::unique_ptr<TrainingLease>> Admit(const std::string& site, bool startup);

  int slots() const { return slots_; }
  int queue_capacity() const { return queue_; }
  int running() const;  // leases holding a slot
  int waiting() const;  // leases waiting for one

 private:
  friend class TrainingLease;
  bool IsNext(const TrainingLease* lease) const FABLOC_REQUIRES(mu_);
  void Leave(TrainingLease* lease);

  SiteRegistry* const registry_;
  const ModelStore* const store_;
  const int slots_;
  const int queue_;

  mutable Mutex mu_;
  std::condition_variable_any cv_;
  int running_ FABLOC_GUARDED_BY(mu_) = 0;
  std::deque<TrainingLease*> waiting_ FABLOC_GUARDED_BY(mu_);  // admission order
};

// One admitted training. Not thread-safe: one thread drives it (admission, wait, training, commit).
class TrainingLease {
 public:
  ~TrainingLease();  // gives back the slot or place and ends the site's training mark

  TrainingLease(const TrainingLease&) = delete;
  TrainingLease& operator=(const TrainingLease&) = delete;

  const std::string& site() const { return site_; }
  // Trainings admitted before this one and not finished then (running or waiting): 0 means it
  // could start at once.
  int ahead_at_admission() const { return ahead_at_admission_; }

  // Waits until this training holds a slot (the earlier ones go first). `cancelled` (may be
  // empty) is polled while it waits. Errors: DEADLINE_EXCEEDED when `deadline` passes,
  // CANCELLED when `cancelled` turns true; the place is given back then.
  Status AwaitSlot(TrainingLeases::Clock::time_point deadline,
                   const std::function<bool()>& cancelled = {});
  // How long AwaitSlot waited.
  std::chrono::milliseconds waited() const { return waited_; }

  // Stores `model` as the site's next version (with a model directory) and serves it unless a
  // newer version serves by then. Returns the version stored. Errors: the store's (the model that
  // served before keeps serving). Call at most once, holding the slot.
  StatusOr<std::string> Commit(std::shared_ptr<const SiteModel> model);
  // Whether the committed version was installed (false: a newer version served already).
  bool installed() const { return installed_; }

  // The error the site shows when this training ends without a commit.
  void RecordFailure(const Status& failure) { failure_ = failure; }

 private:
  friend class TrainingLeases;
  TrainingLease(TrainingLeases* owner, std::string site, bool startup, int ahead)
      : owner_(owner), site_(std::move(site)), startup_(startup), ahead_at_admission_(ahead) {}

  TrainingLeases* const owner_;
  const std::string site_;
  const bool startup_;
  const int ahead_at_admission_;
  // Written by the driving thread under owner_->mu_, read by others under it (IsNext).
  bool holds_slot_ = false;
  bool committed_ = false;
  bool installed_ = false;
  Status failure_;
  std::chrono::milliseconds waited_{0};
};

}  // namespace fabloc::server
