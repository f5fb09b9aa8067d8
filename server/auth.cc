// Authenticator: parsing the API key file, checking bearer tokens in constant
// time, and reloading the file on SIGHUP.
#include "server/auth.h"

#include <fcntl.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <unistd.h>

#include <array>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

namespace fabloc::server {

namespace {

constexpr size_t kMaxKeyFileBytes = 1 << 20;
constexpr size_t kMaxKeyNameLength = 128;
constexpr size_t kMaxTokenLength = 4096;

using Digest = std::array<unsigned char, 32>;

std::string Quote(std::string_view s) {
  constexpr size_t kMax = 100;
  std::string out = "'";
  for (size_t i = 0; i < s.size() && i < kMax; ++i) {
    unsigned char c = static_cast<unsigned char>(s[i]);
    out += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (s.size() > kMax) out += "...";
  return out + "'";
}

bool Sha256(std::string_view data, Digest* out) {
  unsigned int length = 0;
  return EVP_Digest(data.data(), data.size(), out->data(), &length, EVP_sha256(), nullptr) == 1 &&
         length == out->size();
}

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

bool ParseHexDigest(const std::string& hex, Digest* out) {
  if (hex.size() != 2 * out->size()) return false;
  for (size_t i = 0; i < out->size(); ++i) {
    int hi = HexValue(hex[2 * i]), lo = HexValue(hex[2 * i + 1]);
    if (hi < 0 || lo < 0) return false;
    (*out)[i] = static_cast<unsigned char>(hi * 16 + lo);
  }
  return true;
}

bool IsSpace(char c) { return c == ' ' || c == '\t'; }

std::string_view Trim(std::string_view s) {
  while (!s.empty() && IsSpace(s.front())) s.remove_prefix(1);
  while (!s.empty() && IsSpace(s.back())) s.remove_suffix(1);
  return s;
}

// The token of "Bearer <token>" (scheme case-insensitive), or empty when there is none.
std::string_view BearerToken(std::string_view header) {
  header = Trim(header);
  constexpr std::string_view kScheme = "bearer";
  if (header.size() <= kScheme.size() || !IsSpace(header[kScheme.size()])) return {};
  for (size_t i = 0; i < kScheme.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(header[i])) != kScheme[i]) return {};
  }
  std::string_view token = Trim(header.substr(kScheme.size()));
  if (token.size() > kMaxTokenLength) return {};
  for (char c : token) {
    unsigned char u = static_cast<unsigned char>(c);
    if (u <= 0x20 || u >= 0x7f) return {};
  }
  return token;
}

}  // namespace

struct Authenticator::KeySet {
  struct Key {
    std::string name;
    Digest digest{};
    Scope scope = Scope::kLocalize;
    bool all_sites = false;
    std::vector<std::string> sites;
  };
  std::vector<Key> keys;
};

namespace {

using KeySet = Authenticator::KeySet;
using json = nlohmann::json;

Status FieldError(const std::string& path, size_t index, const std::string& field,
                  const std::string& what) {
  std::string where = "keys[" + std::to_string(index) + "]";
  if (!field.empty()) where += "." + field;
  return Status::InvalidArgument("api key file " + path + ": " + where + ": " + what);
}

Status ParseKey(const std::string& path, size_t index, const json& entry, KeySet::Key* key) {
  if (!entry.is_object()) return FieldError(path, index, "", "expected an object");
  for (const auto& [field, value] : entry.items()) {
    if (field != "name" && field != "sha256" && field != "scope" && field != "sites") {
      return FieldError(path, index, "",
                        "unknown field " + Quote(field) + " (expected name, sha256, scope, sites)");
    }
  }
  auto name = entry.find("name");
  if (name == entry.end() || !name->is_string()) {
    return FieldError(path, index, "name", "missing, or not a string");
  }
  key->name = name->get<std::string>();
  if (key->name.empty() || key->name.size() > kMaxKeyNameLength) {
    return FieldError(path, index, "name", "must have 1 to 128 characters");
  }
  for (char c : key->name) {
    if (c < 0x20 || c >= 0x7f) return FieldError(path, index, "name", "must be printable ASCII");
  }

  auto sha = entry.find("sha256");
  if (sha == entry.end() || !sha->is_string()) {
    return FieldError(path, index, "sha256", "missing, or not a string");
  }
  const std::string hex = sha->get<std::string>();
  if (!ParseHexDigest(hex, &key->digest)) {
    return FieldError(path, index, "sha256",
                      "expected 64 hex digits (the SHA-256 of the token, not the token), got " +
                          std::to_string(hex.size()) + " characters");
  }

  auto scope = entry.find("scope");
  if (scope == entry.end() || !scope->is_string()) {
    return FieldError(path, index, "scope", "missing, or not a string");
  }
  const std::string scope_name = scope->get<std::string>();
  if (scope_name == "localize") {
    key->scope = Scope::kLocalize;
  } else if (scope_name == "admin") {
    key->scope = Scope::kAdmin;
  } else {
    return FieldError(path, index, "scope",
                      "expected \"localize\" or \"admin\", got " + Quote(scope_name));
  }

  auto sites = entry.find("sites");
  if (sites == entry.end() || !sites->is_array() || sites->empty()) {
    return FieldError(path, index, "sites", "missing, or not a non-empty array (use [\"*\"] for all)");
  }
  for (size_t s = 0; s < sites->size(); ++s) {
    const json& site = (*sites)[s];
    if (!site.is_string() || site.get<std::string>().empty()) {
      return FieldError(path, index, "sites[" + std::to_string(s) + "]", "expected a non-empty string");
    }
    const std::string name_of_site = site.get<std::string>();
    if (name_of_site == "*") key->all_sites = true;
    key->sites.push_back(name_of_site);
  }
  return Status::Ok();
}

StatusOr<std::shared_ptr<const KeySet>> LoadKeySet(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return Status::InvalidArgument("api key file " + path + ": cannot open: " + std::strerror(errno));
  }
  std::string text;
  text.resize(kMaxKeyFileBytes + 1);
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (in.bad()) {
    return Status::InvalidArgument("api key file " + path + ": read error: " + std::strerror(errno));
  }
  text.resize(static_cast<size_t>(in.gcount()));
  if (text.size() > kMaxKeyFileBytes) {
    return Status::InvalidArgument("api key file " + path + ": larger than 1 MiB");
  }

  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    return Status::InvalidArgument("api key file " + path + ": not valid JSON at byte " +
                                   std::to_string(e.byte) + ": " + e.what());
  }
  if (!root.is_object()) {
    return Status::InvalidArgument("api key file " + path + ": expected a JSON object {\"keys\": [...]}");
  }
  for (const auto& [field, value] : root.items()) {
    if (field != "keys") {
      return Status::InvalidArgument("api key file " + path + ": unknown top-level field " +
                                     Quote(field) + " (expected \"keys\")");
    }
  }
  auto keys = root.find("keys");
  if (keys == root.end() || !keys->is_array()) {
    return Status::InvalidArgument("api key file " + path + ": \"keys\" is missing or not an array");
  }

  auto set = std::make_shared<KeySet>();
  for (size_t i = 0; i < keys->size(); ++i) {
    KeySet::Key key;
    FABLOC_RETURN_IF_ERROR(ParseKey(path, i, (*keys)[i], &key));
    for (size_t j = 0; j < set->keys.size(); ++j) {
      if (set->keys[j].name == key.name) {
        return FieldError(path, i, "name", "duplicate of keys[" + std::to_string(j) + "].name");
      }
      if (set->keys[j].digest == key.digest) {
        return FieldError(path, i, "sha256", "duplicate of keys[" + std::to_string(j) + "].sha256");
      }
    }
    set->keys.push_back(std::move(key));
  }
  return std::shared_ptr<const KeySet>(std::move(set));
}

}  // namespace

const char* ScopeName(Scope scope) { return scope == Scope::kAdmin ? "admin" : "localize"; }

Authenticator::Authenticator(std::string path, bool enabled, std::shared_ptr<const KeySet> keys)
    : path_(std::move(path)), enabled_(enabled), keys_(std::move(keys)) {}

Authenticator::~Authenticator() = default;

StatusOr<std::unique_ptr<Authenticator>> Authenticator::FromFile(const std::string& path) {
  auto keys = LoadKeySet(path);
  if (!keys.ok()) return keys.status();
  return std::unique_ptr<Authenticator>(new Authenticator(path, true, std::move(keys).value()));
}

std::unique_ptr<Authenticator> Authenticator::Disabled() {
  return std::unique_ptr<Authenticator>(new Authenticator("", false, std::make_shared<KeySet>()));
}

Status Authenticator::Reload() {
  if (!enabled_) return Status::Ok();
  auto keys = LoadKeySet(path_);
  if (!keys.ok()) return keys.status();
  keys_.store(std::move(keys).value());
  return Status::Ok();
}

size_t Authenticator::key_count() const { return enabled_ ? keys_.load()->keys.size() : 0; }

StatusOr<std::string> Authenticator::Authenticate(std::string_view authorization, Scope scope,
                                                  std::string_view site) const {
  if (!enabled_) return std::string("anonymous");
  std::string_view token = BearerToken(authorization);
  if (token.empty()) {
    return Status::Unauthenticated("missing bearer token (expected \"Authorization: Bearer <token>\")");
  }
  Digest digest;
  if (!Sha256(token, &digest)) return Status::Internal("SHA-256 of the bearer token failed");

  // Every key is compared, whatever matched before, so timing does not tell which key matched.
  std::shared_ptr<const KeySet> keys = keys_.load();
  size_t match = keys->keys.size();
  for (size_t i = 0; i < keys->keys.size(); ++i) {
    const bool equal = CRYPTO_memcmp(digest.data(), keys->keys[i].digest.data(), digest.size()) == 0;
    match = equal ? i : match;
  }
  if (match == keys->keys.size()) return Status::Unauthenticated("unknown API key");

  const KeySet::Key& key = keys->keys[match];
  if (scope == Scope::kAdmin && key.scope != Scope::kAdmin) {
    std::string message = "API key " + Quote(key.name) + " has scope localize; this operation needs admin";
    if (!site.empty()) message += " on site " + Quote(site);
    return Status::PermissionDenied(message);
  }
  if (!site.empty() && !key.all_sites) {
    bool granted = false;
    for (const std::string& s : key.sites) granted = granted || s == site;
    if (!granted) {
      return Status::PermissionDenied("API key " + Quote(key.name) + " is not granted site " + Quote(site));
    }
  }
  return key.name;
}

Status Authenticator::Authorize(std::string_view authorization, Scope scope,
                                std::string_view site) const {
  return Authenticate(authorization, scope, site).status();
}

}  // namespace fabloc::server
