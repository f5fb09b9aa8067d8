// ModelStore: the site models kept on disk under --model-dir, one directory per site.
//
// Layout: DIR/<site>/<version>.fabloc, where <version> is a zero-padded, increasing integer
// ("000001.fabloc", "000002.fabloc", ...) and each file is the core's checksummed model format
// (docs/model-format.md). Several replicas may share DIR:
//   - Save writes the model to a temporary file (write, fsync, close), then claims the next
//     version with link(2), which fails if another replica took that name first; it then tries
//     the next number. The link is the one atomic step: a reader never sees a partial version
//     file, and a save that fails at any step (write, ENOSPC, fsync, link, the directory's fsync)
//     leaves no version behind, so the previous version keeps serving and is what a restart loads.
//   - DeleteSite renames the site directory away (one atomic step that every replica observes)
//     and then removes it.
// Names starting with '.' are temporary or being deleted and are never listed. A crash during a save
// or a delete leaves one behind; RemoveLeftovers (at start) removes those no live save can own.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/site_model.h"
#include "core/status.h"
#include "server/env.h"

namespace fabloc::server {

struct StoredVersion {
  std::string version;  // "000003"
  uint64_t number = 0;  // 3
  std::string path;     // DIR/<site>/000003.fabloc
};

// Thread-safe (no mutable state; concurrent writers are resolved by the file system).
class ModelStore {
 public:
  // Opens DIR, creating it when missing. Errors name the directory. Files are written through
  // `env` (which must outlive the store).
  static StatusOr<std::unique_ptr<ModelStore>> Open(const std::string& dir,
                                                    Env* env = Env::Default());

  const std::string& dir() const { return dir_; }

  // Sites that have a directory, sorted. Entries that are not valid site names are ignored.
  StatusOr<std::vector<std::string>> ListSites() const;

  // The version files of `site`, newest first; empty when the site has no directory.
  std::vector<StoredVersion> ListVersions(const std::string& site) const;

  // Stores `model` as the next version of `site` and returns that version ("000004"). Errors
  // name the step and the file; nothing of the failed save stays on disk.
  StatusOr<std::string> Save(const std::string& site, const SiteModel& model) const;

  // Removes `site` and all its versions. Errors: NOT_FOUND when it has no directory.
  Status DeleteSite(const std::string& site) const;

  bool HasSite(const std::string& site) const;

  // Removes what crashed saves and deletes left behind: DIR/<site>/.tmp-* files and DIR/.deleted-*
  // directories that this host's dead processes wrote, or that are older than `max_age` (a save
  // takes seconds; another replica's fresh temporary file is its save in flight and is kept).
  // Returns the paths removed; a path that cannot be removed is logged and skipped.
  std::vector<std::string> RemoveLeftovers(
      std::chrono::seconds max_age = std::chrono::minutes(10)) const;

  // "000042" for 42 (six digits at least).
  static std::string FormatVersion(uint64_t number);

 private:
  ModelStore(std::string dir, Env* env) : dir_(std::move(dir)), env_(env) {}
  std::string SiteDir(const std::string& site) const { return dir_ + "/" + site; }
  // Writes `bytes` to the new file `path` and makes them durable.
  Status WriteDurably(const std::string& path, std::string_view bytes) const;

  const std::string dir_;
  Env* const env_;
};

}  // namespace fabloc::server
