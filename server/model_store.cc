// ModelStore: versioned model files per site, claimed race-free with link(2).
#include "server/model_store.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <random>
#include <system_error>

#include "server/request_validation.h"

namespace fabloc::server {
namespace {

namespace fs = std::filesystem;
constexpr const char* kSuffix = ".fabloc";

std::string ErrnoText(int err) { return std::strerror(err); }

// Parses "000012.fabloc" into 12; false for anything else.
bool ParseVersionFile(const std::string& name, uint64_t* number) {
  const size_t suffix_len = std::strlen(kSuffix);
  if (name.size() <= suffix_len || name.compare(name.size() - suffix_len, suffix_len, kSuffix) != 0) {
    return false;
  }
  const size_t digits = name.size() - suffix_len;
  if (digits > 18) return false;
  uint64_t n = 0;
  for (size_t i = 0; i < digits; ++i) {
    if (name[i] < '0' || name[i] > '9') return false;
    n = n * 10 + static_cast<uint64_t>(name[i] - '0');
  }
  *number = n;
  return n > 0;
}

Status SyncDirectory(const std::string& dir) {
  int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return Status::Internal("open directory " + dir + ": " + ErrnoText(errno));
  int rc = ::fsync(fd);
  int err = errno;
  ::close(fd);
  if (rc != 0) return Status::Internal("fsync directory " + dir + ": " + ErrnoText(err));
  return Status::Ok();
}

std::string UniqueSuffix() {
  static std::atomic<uint64_t> counter{0};
  static const uint64_t salt = std::random_device{}();
  return std::to_string(::getpid()) + "-" + std::to_string(salt % 1000000) + "-" +
         std::to_string(counter.fetch_add(1));
}

}  // namespace

StatusOr<std::unique_ptr<ModelStore>> ModelStore::Open(const std::string& dir) {
  if (dir.empty()) return Status::InvalidArgument("--model-dir: empty path");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return Status::Internal("model directory " + dir + ": cannot create: " + ec.message());
  if (!fs::is_directory(dir, ec)) {
    return Status::InvalidArgument("model directory " + dir + ": not a directory");
  }
  if (::access(dir.c_str(), W_OK) != 0) {
    return Status::PermissionDenied("model directory " + dir + ": not writable: " +
                                    ErrnoText(errno));
  }
  return std::unique_ptr<ModelStore>(new ModelStore(dir));
}

StatusOr<std::vector<std::string>> ModelStore::ListSites() const {
  std::vector<std::string> sites;
  std::error_code ec;
  fs::directory_iterator it(dir_, ec);
  if (ec) return Status::Internal("model directory " + dir_ + ": cannot list: " + ec.message());
  for (const fs::directory_entry& entry : it) {
    std::string name = entry.path().filename().string();
    std::error_code type_ec;
    if (!IsValidSiteName(name) || !entry.is_directory(type_ec)) continue;
    sites.push_back(std::move(name));
  }
  std::sort(sites.begin(), sites.end());
  return sites;
}

std::vector<StoredVersion> ModelStore::ListVersions(const std::string& site) const {
  std::vector<StoredVersion> versions;
  std::error_code ec;
  fs::directory_iterator it(SiteDir(site), ec);
  if (ec) return versions;
  for (const fs::directory_entry& entry : it) {
    std::string name = entry.path().filename().string();
    uint64_t number = 0;
    if (!ParseVersionFile(name, &number)) continue;
    versions.push_back(StoredVersion{FormatVersion(number), number, entry.path().string()});
  }
  std::sort(versions.begin(), versions.end(),
            [](const StoredVersion& a, const StoredVersion& b) { return a.number > b.number; });
  return versions;
}

StatusOr<std::string> ModelStore::Save(const std::string& site, const SiteModel& model) const {
  FABLOC_RETURN_IF_ERROR(ValidateSiteName(site));
  const std::string site_dir = SiteDir(site);
  if (::mkdir(site_dir.c_str(), 0755) != 0 && errno != EEXIST) {
    return Status::Internal("model directory " + site_dir + ": cannot create: " + ErrnoText(errno));
  }
  const std::string temp = site_dir + "/.tmp-" + UniqueSuffix() + kSuffix;
  if (Status s = SaveModelFile(model, temp); !s.ok()) {
    ::unlink(temp.c_str());
    return s.WithContext("saving site '" + site + "'");
  }
  std::vector<StoredVersion> existing = ListVersions(site);
  uint64_t number = existing.empty() ? 1 : existing.front().number + 1;
  std::string version;
  for (int attempt = 0;; ++attempt, ++number) {
    version = FormatVersion(number);
    const std::string final_path = site_dir + "/" + version + kSuffix;
    if (::link(temp.c_str(), final_path.c_str()) == 0) break;
    int err = errno;
    if (err != EEXIST || attempt > 1000) {
      ::unlink(temp.c_str());
      return Status::Internal("saving site '" + site + "': link " + temp + " -> " + final_path +
                              ": " + ErrnoText(err));
    }
  }
  ::unlink(temp.c_str());
  FABLOC_RETURN_IF_ERROR(SyncDirectory(site_dir));
  return version;
}

Status ModelStore::DeleteSite(const std::string& site) const {
  FABLOC_RETURN_IF_ERROR(ValidateSiteName(site));
  const std::string site_dir = SiteDir(site);
  const std::string doomed = dir_ + "/.deleted-" + site + "-" + UniqueSuffix();
  if (::rename(site_dir.c_str(), doomed.c_str()) != 0) {
    int err = errno;
    if (err == ENOENT) return Status::NotFound("site '" + site + "' has no stored models");
    return Status::Internal("deleting site '" + site + "': rename " + site_dir + ": " +
                            ErrnoText(err));
  }
  std::error_code ec;
  fs::remove_all(doomed, ec);
  if (ec) {
    return Status::Internal("deleting site '" + site + "': removing " + doomed + ": " +
                            ec.message());
  }
  return SyncDirectory(dir_);
}

bool ModelStore::HasSite(const std::string& site) const {
  struct stat st;
  return ::stat(SiteDir(site).c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

std::string ModelStore::FormatVersion(uint64_t number) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06llu", static_cast<unsigned long long>(number));
  return buf;
}

}  // namespace fabloc::server
