// SiteRegistry: the map from a site to its serving model and state.
#include "server/site_registry.h"

#include <malloc.h>

#include <utility>

namespace fabloc::server {

const char* SiteStateName(SiteState state) {
  switch (state) {
    case SiteState::kServing: return "SERVING";
    case SiteState::kTraining: return "TRAINING";
    case SiteState::kFailed: return "FAILED";
  }
  return "FAILED";
}

ModelHandle SiteRegistry::Find(std::string_view site) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = sites_.find(site);
  return it == sites_.end() ? nullptr : it->second.served;
}

void SiteRegistry::Install(const std::string& site, std::shared_ptr<const SiteModel> model,
                           const std::string& version) {
  auto served = std::make_shared<ServedModel>();
  served->memory_bytes = model->MemoryBytes();
  served->model = std::move(model);
  served->version = version;
  ModelHandle previous;  // released after the lock, so a large model is never freed under it
  {
    std::lock_guard<std::mutex> lock(mu_);
    Entry& entry = sites_[site];
    previous = std::move(entry.served);
    entry.served = std::move(served);
    entry.error.clear();
  }
  previous.reset();  // frees the replaced model now, unless a request in flight still holds it
  // glibc keeps freed heap mapped (a replaced model, a training's scratch); Install runs on training
  // and watcher threads only, so handing it back to the OS here costs no request any latency.
  malloc_trim(0);
}

Status SiteRegistry::BeginTraining(const std::string& site, bool blocks_readiness) {
  std::lock_guard<std::mutex> lock(mu_);
  Entry& entry = sites_[site];
  if (entry.training) {
    return Status(StatusCode::kAborted,
                  "site '" + site + "' is already training; retry when that training has finished");
  }
  entry.training = true;
  entry.blocks_readiness = entry.blocks_readiness || blocks_readiness;
  return Status::Ok();
}

void SiteRegistry::EndTraining(const std::string& site, const Status& outcome, bool keep_failed) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = sites_.find(site);
  if (it == sites_.end()) return;
  Entry& entry = it->second;
  entry.training = false;
  if (entry.served == nullptr && !keep_failed) {
    sites_.erase(it);
    return;
  }
  if (!outcome.ok()) entry.error = outcome.ToString();
}

void SiteRegistry::RecordFailure(const std::string& site, const std::string& error) {
  std::lock_guard<std::mutex> lock(mu_);
  sites_[site].error = error;
}

Status SiteRegistry::Remove(const std::string& site) {
  ModelHandle previous;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = sites_.find(site);
    if (it == sites_.end()) return Status::NotFound("site '" + site + "' does not exist");
    if (it->second.training) {
      return Status::FailedPrecondition("site '" + site +
                                        "' is training; delete it when the training has finished");
    }
    previous = std::move(it->second.served);
    sites_.erase(it);
  }
  return Status::Ok();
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
  std::lock_guard<std::mutex> lock(mu_);
  auto it = sites_.find(site);
  if (it == sites_.end()) return std::nullopt;
  return Snapshot(it->first, it->second);
}

std::vector<SiteSnapshot> SiteRegistry::List() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<SiteSnapshot> out;
  out.reserve(sites_.size());
  for (const auto& [name, entry] : sites_) out.push_back(Snapshot(name, entry));
  return out;
}

}  // namespace fabloc::server
