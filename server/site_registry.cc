// SiteRegistry: the map from a site to its serving model and state.
#include "server/site_registry.h"

#include <malloc.h>

#include <utility>

#include "server/error_reason.h"

namespace fabloc::server {

const char* SiteStateName(SiteState state) {
  switch (state) {
    case SiteState::kServing: return "SERVING";
    case SiteState::kTraining: return "TRAINING";
    case SiteState::kFailed: return "FAILED";
  }
  return "FAILED";
}

uint64_t VersionNumber(std::string_view version) {
  if (version.empty() || version.size() > 18) return 0;
  uint64_t n = 0;
  for (char c : version) {
    if (c < '0' || c > '9') return 0;
    n = n * 10 + static_cast<uint64_t>(c - '0');
  }
  return n;
}

namespace {

ModelHandle MakeServed(std::shared_ptr<const SiteModel> model, const std::string& version) {
  auto served = std::make_shared<ServedModel>();
  served->memory_bytes = model->MemoryBytes();
  served->model = std::move(model);
  served->version = version;
  return served;
}

// Frees a replaced model now (unless a request in flight still holds it), and hands the heap freed
// since back to the OS: glibc keeps it mapped (a replaced model, and a training's scratch, which a
// site's first model replaces nothing but leaves behind). Installs run on training and watcher
// threads only, so this costs no request any latency.
void Release(ModelHandle previous) {
  previous.reset();
  malloc_trim(0);
}

}  // namespace

ModelHandle SiteRegistry::Find(std::string_view site) const {
  MutexLock lock(&mu_);
  auto it = sites_.find(site);
  return it == sites_.end() ? nullptr : it->second.served;
}

ModelHandle SiteRegistry::SwapLocked(const std::string& site, ModelHandle served) {
  Entry& entry = sites_[site];
  ModelHandle previous = std::move(entry.served);
  entry.served = std::move(served);
  entry.error.clear();
  return previous;
}

void SiteRegistry::Install(const std::string& site, std::shared_ptr<const SiteModel> model,
                           const std::string& version) {
  ModelHandle served = MakeServed(std::move(model), version);
  ModelHandle previous;
  {
    MutexLock lock(&mu_);
    previous = SwapLocked(site, std::move(served));
  }
  Release(std::move(previous));
  Changed();
}

bool SiteRegistry::InstallIfNewer(const std::string& site, std::shared_ptr<const SiteModel> model,
                                  const std::string& version,
                                  std::optional<uint64_t> unless_removed_since) {
  ModelHandle served = MakeServed(std::move(model), version);
  ModelHandle previous;
  {
    MutexLock lock(&mu_);
    if (deleting_.count(site)) return false;
    if (unless_removed_since && *unless_removed_since != removals_) return false;
    auto it = sites_.find(site);
    if (it != sites_.end() && it->second.served != nullptr &&
        VersionNumber(it->second.served->version) >= VersionNumber(version)) {
      return false;
    }
    previous = SwapLocked(site, std::move(served));
  }
  Release(std::move(previous));
  Changed();
  return true;
}

uint64_t SiteRegistry::removals() const {
  MutexLock lock(&mu_);
  return removals_;
}

Status SiteRegistry::BeginTraining(const std::string& site, bool blocks_readiness) {
  FABLOC_RETURN_IF_ERROR(MarkTraining(site, blocks_readiness));
  Changed();
  return Status::Ok();
}

Status SiteRegistry::MarkTraining(const std::string& site, bool blocks_readiness) {
  MutexLock lock(&mu_);
  if (deleting_.count(site)) {
    return Status::FailedPrecondition("site '" + site + "' is being deleted; train it again afterwards")
        .WithReason(reason::kSiteDeleting);
  }
  Entry& entry = sites_[site];
  if (entry.training) {
    return Status(StatusCode::kAborted,
                  "site '" + site + "' is already training; retry when that training has finished")
        .WithReason(reason::kSiteTraining);
  }
  entry.training = true;
  entry.blocks_readiness = entry.blocks_readiness || blocks_readiness;
  return Status::Ok();
}

void SiteRegistry::EndTraining(const std::string& site, const Status& outcome, bool keep_failed) {
  {
    MutexLock lock(&mu_);
    auto it = sites_.find(site);
    if (it == sites_.end()) return;
    Entry& entry = it->second;
    entry.training = false;
    if (entry.served == nullptr && !keep_failed) {
      sites_.erase(it);
    } else if (!outcome.ok()) {
      entry.error = outcome.ToString();
    }
  }
  Changed();
}

void SiteRegistry::RecordFailure(const std::string& site, const std::string& error) {
  {
    MutexLock lock(&mu_);
    sites_[site].error = error;
  }
  Changed();
}

Status SiteRegistry::Remove(const std::string& site) {
  ModelHandle previous;
  {
    MutexLock lock(&mu_);
    auto it = sites_.find(site);
    if (it == sites_.end()) {
      return Status::NotFound("site '" + site + "' does not exist").WithReason(reason::kSiteNotFound);
    }
    if (it->second.training) {
      return Status::FailedPrecondition("site '" + site +
                                        "' is training; delete it when the training has finished")
          .WithReason(reason::kSiteTraining);
    }
    previous = std::move(it->second.served);
    sites_.erase(it);
    ++removals_;
  }
  Changed();
  return Status::Ok();
}

Status SiteRegistry::BeginDelete(const std::string& site) {
  MutexLock lock(&mu_);
  auto it = sites_.find(site);
  if (it != sites_.end() && it->second.training) {
    return Status::FailedPrecondition("site '" + site +
                                      "' is training; delete it when the training has finished")
        .WithReason(reason::kSiteTraining);
  }
  if (!deleting_.insert(site).second) {
    return Status(StatusCode::kAborted, "site '" + site + "' is already being deleted")
        .WithReason(reason::kSiteDeleting);
  }
  return Status::Ok();
}

void SiteRegistry::EndDelete(const std::string& site, bool removed) {
  ModelHandle previous;
  {
    MutexLock lock(&mu_);
    deleting_.erase(site);
    if (!removed) return;
    auto it = sites_.find(site);
    if (it != sites_.end()) {
      previous = std::move(it->second.served);
      sites_.erase(it);
    }
    ++removals_;
  }
  Changed();
}

SiteSnapshot SiteRegistry::Snapshot(const std::string& name, const Entry& entry) {
  SiteSnapshot s;
  s.name = name;
  s.served = entry.served;
  s.error = entry.error;
  s.blocks_readiness = entry.served == nullptr && entry.blocks_readiness;
  if (entry.served != nullptr) {
    s.state = SiteState::kServing;
    s.retraining = entry.training;
  } else {
    s.state = entry.training ? SiteState::kTraining : SiteState::kFailed;
  }
  return s;
}

std::optional<SiteSnapshot> SiteRegistry::Get(std::string_view site) const {
  MutexLock lock(&mu_);
  auto it = sites_.find(site);
  if (it == sites_.end()) return std::nullopt;
  return Snapshot(it->first, it->second);
}

std::vector<SiteSnapshot> SiteRegistry::List() const {
  MutexLock lock(&mu_);
  std::vector<SiteSnapshot> out;
  out.reserve(sites_.size());
  for (const auto& [name, entry] : sites_) out.push_back(Snapshot(name, entry));
  return out;
}

}  // namespace fabloc::server
