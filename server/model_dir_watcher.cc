// ModelDirWatcher: startup load and periodic sync of the model directory into the registry.
#include "server/model_dir_watcher.h"

#include <spdlog/spdlog.h>
#include <sys/stat.h>


namespace fabloc::server {
namespace {

ino_t InodeOf(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 ? st.st_ino : 0;
}

}  // namespace

ModelDirWatcher::ModelDirWatcher(const ModelStore* store, SiteRegistry* registry)
    : store_(store), registry_(registry) {}

ModelDirWatcher::~ModelDirWatcher() { Stop(); }

bool ModelDirWatcher::IsKnownBad(const std::string& path) {
  auto it = bad_files_.find(path);
  if (it == bad_files_.end()) return false;
  if (it->second == InodeOf(path)) return true;
  bad_files_.erase(it);  // the name now holds another file (site deleted and trained again)
  return false;
}

void ModelDirWatcher::SyncSite(const std::string& site) {
  std::optional<SiteSnapshot> snap = registry_->Get(site);
  if (snap && (snap->retraining || snap->state == SiteState::kTraining)) return;
  const std::string loaded = snap && snap->served ? snap->served->version : "";
  // Taken before loading: a removal of any site after this point makes the load stale.
  const uint64_t removals = registry_->removals();
  std::vector<StoredVersion> versions = store_->ListVersions(site);
  std::string refused;  // the newer versions this pass refused, kept as the site's error
  for (const StoredVersion& v : versions) {
    if (v.version == loaded) return;
    if (IsKnownBad(v.path)) continue;
    StatusOr<std::shared_ptr<const SiteModel>> model = LoadModelFile(v.path);
    if (model.ok()) {
      if (loaded_hook_) loaded_hook_(site, v.version);
      if (!registry_->InstallIfNewer(site, *model, v.version, removals)) {
        spdlog::info("site '{}': not installing version {} from {}: a newer version serves, or the "
                     "site was deleted, while it loaded", site, v.version, v.path);
        return;
      }
      if (!refused.empty()) registry_->RecordFailure(site, refused);
      const ModelInfo& info = (*model)->info();
      spdlog::info("site '{}': loaded version {} from {} ({} places, {} access points, {} bytes)",
                   site, v.version, v.path, info.places, info.access_points,
                   (*model)->MemoryBytes());
      return;
    }
    bad_files_[v.path] = InodeOf(v.path);
    spdlog::error("site '{}': skipping model file {}: {}", site, v.path, model.status().ToString());
    if (refused.empty()) refused = v.path + ": " + model.status().ToString();
    registry_->RecordFailure(site, refused);
    failed_sites_.insert(site);
  }
}

void ModelDirWatcher::SyncOnce() {
  MutexLock lock(&sync_mu_);
  StatusOr<std::vector<std::string>> sites = store_->ListSites();
  if (!sites.ok()) {
    spdlog::error("model directory sync: {}", sites.status().ToString());
    return;
  }
  std::set<std::string> on_disk(sites->begin(), sites->end());
  for (const std::string& site : *sites) SyncSite(site);
  for (const SiteSnapshot& snap : registry_->List()) {
    if (on_disk.count(snap.name) || snap.retraining || snap.state == SiteState::kTraining) continue;
    // A site without a model is ours to drop only if it failed to load from the directory (a
    // default site whose training failed stays listed as FAILED).
    if (snap.served == nullptr && !failed_sites_.count(snap.name)) continue;
    // Re-check: a training in this process may have created the directory since the listing.
    if (store_->HasSite(snap.name)) continue;
    failed_sites_.erase(snap.name);
    if (registry_->Remove(snap.name).ok()) {
      spdlog::info("site '{}': its directory was removed from {}; unloaded", snap.name,
                   store_->dir());
    }
  }
}

void ModelDirWatcher::Start(std::chrono::milliseconds interval) {
  thread_ = std::thread([this, interval] {
    for (;;) {
      {
        MutexLock lock(&mu_);
        const auto wake = std::chrono::steady_clock::now() + interval;
        while (!stop_ && std::chrono::steady_clock::now() < wake) lock.WaitUntil(&cv_, wake);
        if (stop_) return;
      }
      SyncOnce();
    }
  });
}

void ModelDirWatcher::Stop() {
  {
    MutexLock lock(&mu_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

}  // namespace fabloc::server
