// ModelDirWatcher: keeps the registry in step with the model directory.
//
// At start, LoadAll() loads the newest good version of every stored site; a corrupt or unreadable
// file is logged, remembered as bad and skipped, so an older good version serves instead (the site
// is FAILED only when no version loads). Afterwards a background thread repeats the same pass every
// interval: a version that another replica sharing the directory stored is loaded and swapped in,
// and a site whose directory another replica deleted is unloaded. Sites that are training in this
// process are left alone; their training installs what it stores.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "server/model_store.h"
#include "server/site_registry.h"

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

 private:
  void SyncSite(const std::string& site);
  bool IsKnownBad(const std::string& path);

  const ModelStore* const store_;
  SiteRegistry* const registry_;

  std::mutex sync_mu_;                     // serializes passes
  std::map<std::string, ino_t> bad_files_;  // guarded by sync_mu_: path -> inode found corrupt
  std::set<std::string> failed_sites_;       // guarded by sync_mu_: sites a load failed for

  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;  // guarded by mu_
  std::thread thread_;
};

}  // namespace fabloc::server
