// ModelStore: the site models kept on disk under --model-dir, one directory per site.
//
// Layout: DIR/<site>/<version>.fabloc, where <version> is a zero-padded, increasing integer
// ("000001.fabloc", "000002.fabloc", ...) and each file is the core's checksummed model format
// (docs/model-format.md). Several replicas may share DIR:
//   - Save writes the model to a temporary file (core SaveModelFile: write, fsync, rename), then
//     claims the next version with link(2), which fails if another replica took that name first;
//     it then tries the next number. A reader therefore never sees a partial version file.
//   - DeleteSite renames the site directory away (one atomic step that every replica observes)
//     and then removes it.
// Names starting with '.' are temporary or being deleted and are never listed.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/site_model.h"
#include "core/status.h"

namespace fabloc::server {

struct StoredVersion {
  std::string version;  // "000003"
  uint64_t number = 0;  // 3
  std::string path;     // DIR/<site>/000003.fabloc
};

// Thread-safe (no mutable state; concurrent writers are resolved by the file system).
class ModelStore {
 public:
  // Opens DIR, creating it when missing. Errors name the directory.
  static StatusOr<std::unique_ptr<ModelStore>> Open(const std::string& dir);

  const std::string& dir() const { return dir_; }

  // Sites that have a directory, sorted. Entries that are not valid site names are ignored.
  StatusOr<std::vector<std::string>> ListSites() const;

  // The version files of `site`, newest first; empty when the site has no directory.
  std::vector<StoredVersion> ListVersions(const std::string& site) const;

  // Stores `model` as the next version of `site` and returns that version ("000004").
  StatusOr<std::string> Save(const std::string& site, const SiteModel& model) const;

  // Removes `site` and all its versions. Errors: NOT_FOUND when it has no directory.
  Status DeleteSite(const std::string& site) const;

  bool HasSite(const std::string& site) const;

  // "000042" for 42 (six digits at least).
  static std::string FormatVersion(uint64_t number);

 private:
  explicit ModelStore(std::string dir) : dir_(std::move(dir)) {}
  std::string SiteDir(const std::string& site) const { return dir_ + "/" + site; }

  const std::string dir_;
};

}  // namespace fabloc::server
