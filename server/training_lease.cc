// TrainingLeases: admission, the wait for a slot, the commit and the clean-up of a training.
#include "server/training_lease.h"

#include <algorithm>
#include <utility>

#include "server/error_reason.h"

namespace fabloc::server {
namespace {

using Clock = TrainingLeases::Clock;

// How often a waiting training looks at its client's cancellation.
constexpr std::chrono::milliseconds kCancelPoll{50};

// The next in-memory version of `site` when there is no model directory.
std::string NextMemoryVersion(const SiteRegistry& registry, const std::string& site) {
  ModelHandle current = registry.Find(site);
  return ModelStore::FormatVersion((current ? VersionNumber(current->version) : 0) + 1);
}

}  // namespace

TrainingLeases::TrainingLeases(SiteRegistry* registry, const ModelStore* store, int slots, int queue)
    : registry_(registry), store_(store), slots_(std::max(1, slots)), queue_(std::max(0, queue)) {}

StatusOr<std::unique_ptr<TrainingLease>> TrainingLeases::Admit(const std::string& site,
                                                               bool startup) {
  MutexLock lock(&mu_);
  const int taken = running_ + static_cast<int>(waiting_.size());
  if (taken >= slots_ + queue_) {
    return Status::ResourceExhausted(
               "every training place is taken (" + std::to_string(running_) + " training, " +
               std::to_string(waiting_.size()) + " waiting; --train-threads " +
               std::to_string(slots_) + ", --train-queue " + std::to_string(queue_) +
               "); retry later")
        .WithReason(reason::kTrainQueueFull);
  }
  // Lock order: leases, then registry (the registry never calls back).
  FABLOC_RETURN_IF_ERROR(registry_->BeginTraining(site, startup));
  std::unique_ptr<TrainingLease> lease(new TrainingLease(this, site, startup, taken));
  waiting_.push_back(lease.get());
  return lease;
}

int TrainingLeases::running() const {
  MutexLock lock(&mu_);
  return running_;
}

int TrainingLeases::waiting() const {
  MutexLock lock(&mu_);
  return static_cast<int>(waiting_.size());
}

bool TrainingLeases::IsNext(const TrainingLease* lease) const {
  return running_ < slots_ && !waiting_.empty() && waiting_.front() == lease;
}

void TrainingLeases::Leave(TrainingLease* lease) {
  {
    MutexLock lock(&mu_);
    if (lease->holds_slot_) {
      --running_;
      lease->holds_slot_ = false;
    } else {
      auto it = std::find(waiting_.begin(), waiting_.end(), lease);
      if (it != waiting_.end()) waiting_.erase(it);
    }
  }
  cv_.notify_all();  // the next in line may start, or moved up
}

Status TrainingLease::AwaitSlot(Clock::time_point deadline, const std::function<bool()>& cancelled) {
  const Clock::time_point start = Clock::now();
  Status outcome;
  {
    MutexLock lock(&owner_->mu_);
    for (;;) {
      if (owner_->IsNext(this)) {
        owner_->waiting_.pop_front();
        ++owner_->running_;
        holds_slot_ = true;
        break;
      }
      const Clock::time_point now = Clock::now();
      if (cancelled && cancelled()) {
        outcome = Status::Cancelled("Train cancelled by the client while it waited for a training slot");
        break;
      }
      if (now >= deadline) {
        outcome = Status::DeadlineExceeded(
            "deadline passed while the training of site '" + site_ + "' waited for a slot (" +
            std::to_string(ahead_at_admission_) + " trainings were ahead of it)");
        break;
      }
      Clock::time_point wake = deadline;
      if (cancelled) wake = std::min(wake, now + kCancelPoll);
      lock.WaitUntil(&owner_->cv_, wake);
    }
  }
  waited_ = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - start);
  if (!outcome.ok()) owner_->Leave(this);
  return outcome;
}

StatusOr<std::string> TrainingLease::Commit(std::shared_ptr<const SiteModel> model) {
  std::string version;
  if (owner_->store_ != nullptr) {
    StatusOr<std::string> saved = owner_->store_->Save(site_, *model);
    if (!saved.ok()) {
      failure_ = saved.status().WithReason(reason::kStorageFailed);
      return failure_;
    }
    version = *saved;
  } else {
    version = NextMemoryVersion(*owner_->registry_, site_);
  }
  installed_ = owner_->registry_->InstallIfNewer(site_, std::move(model), version);
  committed_ = true;
  return version;
}

TrainingLease::~TrainingLease() {
  owner_->Leave(this);
  owner_->registry_->EndTraining(site_, committed_ ? Status::Ok() : failure_, startup_);
}

}  // namespace fabloc::server
