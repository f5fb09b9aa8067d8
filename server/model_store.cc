// ModelStore: versioned model files per site, claimed race-free with link(2).
#include "server/model_store.h"

#include <fcntl.h>
#include <signal.h>
#include <spdlog/spdlog.h>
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

std::string HostName() {
  char name[256] = {};
  if (::gethostname(name, sizeof name - 1) != 0 || name[0] == '\0') return "unknown-host";
  return name;
}

// "<pid>-<salt>-<n>@<host>": unique across the replicas sharing a directory, and telling a later
// start which process of which host wrote it.
std::string UniqueSuffix() {
  static std::atomic<uint64_t> counter{0};
  static const uint64_t salt = std::random_device{}();
  return std::to_string(::getpid()) + "-" + std::to_string(salt % 1000000) + "-" +
         std::to_string(counter.fetch_add(1)) + "@" + HostName();
}

// Whether a leftover named `name` (".tmp-<suffix>.fabloc" or ".deleted-<site>-<suffix>") was
// written by a process of this host that no longer runs.
bool WrittenByADeadLocalProcess(const std::string& name) {
  const size_t at = name.rfind('@');
  if (at == std::string::npos) return false;
  std::string host = name.substr(at + 1);
  if (host.size() > std::strlen(kSuffix) &&
      host.compare(host.size() - std::strlen(kSuffix), std::strlen(kSuffix), kSuffix) == 0) {
    host.resize(host.size() - std::strlen(kSuffix));
  }
  if (host != HostName()) return false;
  // The pid is the digits after the last '-' before the salt and counter: "...-<pid>-<salt>-<n>@".
  size_t end = at;
  for (int dashes = 0; dashes < 2; ++dashes) {
    end = name.rfind('-', end - 1);
    if (end == std::string::npos || end == 0) return false;
  }
  const size_t begin = name.rfind('-', end - 1);
  if (begin == std::string::npos) return false;
  const std::string pid_text = name.substr(begin + 1, end - begin - 1);
  if (pid_text.empty() || pid_text.size() > 9 ||
      pid_text.find_first_not_of("0123456789") != std::string::npos) {
    return false;
  }
  const pid_t pid = static_cast<pid_t>(std::stol(pid_text));
  return pid != ::getpid() && ::kill(pid, 0) != 0 && errno == ESRCH;
}

bool OlderThan(const fs::path& path, std::chrono::system_clock::time_point now,
               std::chrono::seconds age) {
  struct stat st;
  if (::lstat(path.c_str(), &st) != 0) return false;
  const auto written = std::chrono::system_clock::from_time_t(st.st_mtim.tv_sec);
  return now - written > age;
}

}  // namespace

StatusOr<std::unique_ptr<ModelStore>> ModelStore::Open(const std::string& dir, Env* env) {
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
  return std::unique_ptr<ModelStore>(new ModelStore(dir, env));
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

Status ModelStore::WriteDurably(const std::string& path, std::string_view bytes) const {
  StatusOr<std::unique_ptr<WritableFile>> file = env_->NewWritableFile(path);
  if (!file.ok()) return file.status();
  FABLOC_RETURN_IF_ERROR((*file)->Append(bytes));
  FABLOC_RETURN_IF_ERROR((*file)->Sync());
  return (*file)->Close();
}

StatusOr<std::string> ModelStore::Save(const std::string& site, const SiteModel& model) const {
  FABLOC_RETURN_IF_ERROR(ValidateSiteName(site));
  const std::string context = "saving site '" + site + "'";
  const std::string site_dir = SiteDir(site);
  if (Status s = env_->CreateDir(site_dir); !s.ok()) return s.WithContext(context);
  const std::string temp = site_dir + "/.tmp-" + UniqueSuffix() + kSuffix;
  if (Status s = WriteDurably(temp, model.Serialize()); !s.ok()) {
    env_->Unlink(temp);
    return s.WithContext(context);
  }
  std::vector<StoredVersion> existing = ListVersions(site);
  uint64_t number = existing.empty() ? 1 : existing.front().number + 1;
  std::string final_path;
  for (int attempt = 0;; ++attempt, ++number) {
    final_path = site_dir + "/" + FormatVersion(number) + kSuffix;
    Status linked = env_->Link(temp, final_path);
    if (linked.ok()) break;
    if (linked.code() != StatusCode::kAlreadyExists || attempt > 1000) {
      env_->Unlink(temp);
      return linked.WithContext(context);
    }
  }
  env_->Unlink(temp);
  // Without the directory's fsync the new name may not survive a crash; a version the caller
  // was told failed must not appear later either, so it is taken back.
  if (Status synced = env_->SyncDir(site_dir); !synced.ok()) {
    env_->Unlink(final_path);
    return synced.WithContext(context);
  }
  return FormatVersion(number);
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
  return env_->SyncDir(dir_);
}

std::vector<std::string> ModelStore::RemoveLeftovers(std::chrono::seconds max_age) const {
  std::vector<std::string> removed;
  const std::chrono::system_clock::time_point now = env_->Now();
  auto remove = [&](const fs::path& path) {
    std::error_code ec;
    fs::remove_all(path, ec);
    if (ec) {
      spdlog::warn("model directory: cannot remove leftover {}: {}", path.string(), ec.message());
    } else {
      removed.push_back(path.string());
    }
  };
  auto leftover = [&](const fs::path& path) {
    const std::string name = path.filename().string();
    return WrittenByADeadLocalProcess(name) || OlderThan(path, now, max_age);
  };
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir_, ec)) {
    const std::string name = entry.path().filename().string();
    std::error_code type_ec;
    if (name.rfind(".deleted-", 0) == 0) {
      if (leftover(entry.path())) remove(entry.path());
      continue;
    }
    if (!IsValidSiteName(name) || !entry.is_directory(type_ec)) continue;
    std::error_code site_ec;
    for (const fs::directory_entry& file : fs::directory_iterator(entry.path(), site_ec)) {
      if (file.path().filename().string().rfind(".tmp-", 0) == 0 && leftover(file.path())) {
        remove(file.path());
      }
    }
  }
  return removed;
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
