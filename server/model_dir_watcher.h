// ModelDirWatcher: keeps the registry in step with the model directory.
//
// At start, LoadAll() loads the newest good version of every stored site; a corrupt or unreadable
// file is logged, remembered as bad and skipped, so an older good version serves instead (the site
// is FAILED only when no version loads). Afterwards a background thread repeats the same pass every
// interval: a version that another replica sharing the directory stored is loaded and swapped in,
// and a site whose directory another replica deleted is unloaded. Sites that are training in this
// process are left alone; their training installs what it stores. A load is slow and nothing is
// locked meanwhile, so the install that follows it is conditional (SiteRegistry::InstallIfNewer):
// it never puts an older version back over one a training installed meanwhile, and never brings
// back a site deleted meanwhile.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <condition_variable>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <thread>

#include "server/model_store.h"
#include "server/site_registry.h"
#include "server/thread_annotations.h"

namespace fabloc::server {

// Thread-safe. The store and registry must outlive it.
class ModelDirWatcher {
 public:
  ModelDirWatcher(const ModelStore* store, SiteRegistry* registry);
  ~ModelDirWatcher();  // Stop()

  // One synchronous pass over the directory (what the thread does each interval).
  void SyncOnce();
  void LoadAll() { SyncOnce(); }

  // Starts the background pass every `interval`. Call at most once.
  void Start(std::chrono::milliseconds interval);
  // Stops and joins the background thread. Idempotent.
  void Stop();

  // Tests only: runs after a version was loaded and before it is installed, on the syncing
  // thread, so a test can make a training or a delete happen right there.
  void SetLoadedHookForTest(std::function<void(const std::string& site, const std::string& version)> hook) {
    loaded_hook_ = std::move(hook);
  }

 private:
  void SyncSite(const std::string& site) FABLOC_REQUIRES(sync_mu_);
  bool IsKnownBad(const std::string& path) FABLOC_REQUIRES(sync_mu_);

  const ModelStore* const store_;
  SiteRegistry* const registry_;

  std::function<void(const std::string&, const std::string&)> loaded_hook_;

  Mutex sync_mu_;  // serializes passes
  std::map<std::string, ino_t> bad_files_ FABLOC_GUARDED_BY(sync_mu_);  // path -> inode found corrupt
  std::set<std::string> failed_sites_ FABLOC_GUARDED_BY(sync_mu_);      // sites a load failed for

  Mutex mu_;
  std::condition_variable_any cv_;
  bool stop_ FABLOC_GUARDED_BY(mu_) = false;
  std::thread thread_;
};

}  // namespace fabloc::server
